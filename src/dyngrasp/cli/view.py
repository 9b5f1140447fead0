"""``dyngrasp view FILE``: a trial recording (``dyngrasp run --record``) in the browser.

The file is read and checked before anything listens; the page is served on 127.0.0.1
unless ``--host`` says otherwise (:mod:`dyngrasp.viewer`).
"""

from __future__ import annotations

import sys

from dyngrasp.cli.common import add_json, nonnegative_float, note, print_result
from dyngrasp.errors import DyngraspError

#: Addresses that only this machine reaches.
LOOPBACK = ("127.0.0.1", "localhost", "::1")


def port(s: str) -> int:
    """A TCP port number in [1, 65535]."""
    import argparse

    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a port number, got {s[:40]!r}") from None
    if not 0 < v < 65536:
        raise argparse.ArgumentTypeError(f"must be a port number in [1, 65535], got {v}")
    return v


def cmd_view(a) -> None:
    """Serve the recording ``a.file`` until interrupted."""
    from dyngrasp.sim.recording import load_recording
    from dyngrasp.viewer import serve

    if not a.host.strip():
        raise DyngraspError("--host is empty: give an address to listen on, e.g. 127.0.0.1")
    rec = load_recording(a.file)

    def ready(url: str) -> None:
        print_result({"url": url, "file": a.file}, a.json, f"viewing {a.file} at {url}")
        sys.stdout.flush()
        if not a.json:
            sys.stderr.write("dyngrasp: note: press Ctrl-C to stop\n")

    if a.time_s > rec.duration_s:
        raise DyngraspError(
            f"--time-s {a.time_s:g} is past the end of {a.file} ({rec.duration_s:.3f} s): "
            "give a time within the trial"
        )
    if a.host not in LOOPBACK:
        note(
            f"--host {a.host}: anyone who can reach port {a.port} there sees the recording "
            "(the page has no login)"
        )
    serve(rec, a.host, a.port, ready=ready, t=a.time_s)


def register(sub) -> None:
    """Add ``view`` to the subcommands ``sub``."""
    from dyngrasp.viewer import DEFAULT_HOST, DEFAULT_PORT

    v = sub.add_parser(
        "view",
        help="show a trial recording in the browser",
        description="Serve a page showing a recording of `dyngrasp run --record` (or `bench "
        "--record-dir`) in 3D with a timeline, overlays and the controller's cycles.",
    )
    v.add_argument("file", help="the recording")
    v.add_argument(
        "--port", type=port, default=DEFAULT_PORT, help=f"the port; default {DEFAULT_PORT}"
    )
    v.add_argument(
        "--host",
        default=DEFAULT_HOST,
        help=f"the address to listen on; default {DEFAULT_HOST} (this machine only: reach it "
        "from elsewhere through an SSH tunnel)",
    )
    v.add_argument(
        "--time-s",
        type=nonnegative_float,
        default=0.0,
        help="the simulated time (s) the page opens at; default 0",
    )
    add_json(v)
    v.set_defaults(fn=cmd_view)
