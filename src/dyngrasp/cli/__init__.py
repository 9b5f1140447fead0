"""The ``dyngrasp`` command line. Every command takes ``--json`` (machine-readable output);
bad input gets one line on stderr naming the problem and the fix, and exit code 2.

One module per command family:

* :mod:`~dyngrasp.cli.catalog`: ``robot urdf|info|add|remove``, ``objects``,
  ``object add|remove``;
* :mod:`~dyngrasp.cli.tasks`: ``tasks``;
* :mod:`~dyngrasp.cli.trial`: ``run``, ``demo``;
* :mod:`~dyngrasp.cli.sweep`: ``bench`` (a sweep of trials), ``report``;
* :mod:`~dyngrasp.cli.parts`: ``bench planning|prediction|reachability|motion-aware``;
* :mod:`~dyngrasp.cli.build`: ``build all|grasps|reachability|motion-aware|predictor``;
* :mod:`~dyngrasp.cli.show`: ``grasps show``, ``reachability plot``;
* :mod:`~dyngrasp.cli.view`: ``view`` (a trial recording in the browser);

and :mod:`~dyngrasp.cli.common`, what they share. Trial-option flags come from
:data:`dyngrasp.options.OPTIONS` and ``--method`` from :data:`dyngrasp.options.METHOD`.
"""

from __future__ import annotations

import argparse
import json
import sqlite3
import sys

from dyngrasp.cli import build, catalog, parts, show, sweep, tasks, trial, view
from dyngrasp.cli.common import CliParser
from dyngrasp.errors import DyngraspError

DESCRIPTION = (
    "Dynamic grasping of moving objects. Every command takes --json (machine-readable "
    "output); bad input gets one line on stderr naming the problem, and exit code 2. "
    "`dyngrasp COMMAND --help` lists a command's flags."
)


class _TopParser(CliParser):
    """The top parser: ``bench <part>`` (a part benchmark) is read as the one command
    ``"bench <part>"``, so the sweep (``bench [flags]``) and each part have their own
    parser and flags."""

    def parse_known_args(self, args=None, namespace=None):
        args = list(sys.argv[1:] if args is None else args)
        if len(args) >= 2 and args[0] == "bench" and args[1] in parts.PARTS:
            args = [f"bench {args[1]}", *args[2:]]
        return super().parse_known_args(args, namespace)


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command (each command's ``fn`` is in ``set_defaults``)."""
    from dyngrasp.cli.common import robot_choices

    robots = ", ".join(robot_choices())
    ap = _TopParser(prog="dyngrasp", description=DESCRIPTION)
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="COMMAND", parser_class=CliParser)
    catalog.register(sub, robots)
    tasks.register(sub, robots)
    trial.register(sub, robots)
    sweep.register(sub, robots, list(parts.PARTS))
    parts.register(sub, robots)
    sweep.register_report(sub)
    build.register(sub, robots)
    show.register(sub, robots)
    view.register(sub)
    return ap


def _paths(args: argparse.Namespace) -> str:
    """The files a command's flags name (``--db``, ``--out``, ...), for an error that
    does not name its own."""
    flags = (
        "db",
        "old",
        "new",
        "md",
        "task_file",
        "out",
        "video",
        "record",
        "record_dir",
        "gif",
        "png",
        "plot",
    )
    given = [f"--{f.replace('_', '-')} {getattr(args, f)}" for f in flags if getattr(args, f, None)]
    return ", ".join(given) or "its files"


def failure_message(e: BaseException, args: argparse.Namespace) -> str:
    """One line for an error of the system or of a file's contents that reached the
    command line: what failed, on which file, and what to do."""
    if isinstance(e, OSError):
        where = e.filename or _paths(args)
        reason = e.strerror or type(e).__name__
        return f"{where}: {reason} (check the path exists, is the right kind and is writable)"
    if isinstance(e, sqlite3.Error):
        db = getattr(args, "db", None) or _paths(args)
        return f"{db}: SQLite error: {e} (give an intact dyngrasp results database)"
    if isinstance(e, json.JSONDecodeError):
        return f"{_paths(args)}: not valid JSON ({e.msg}, line {e.lineno}): fix or regenerate it"
    if isinstance(e, UnicodeError):
        return f"{_paths(args)}: not UTF-8 text ({e}): give a text file"
    return f"{_paths(args)}: input nested too deeply to read: give a flat file"


def main(argv: list[str] | None = None) -> int:
    """Run the command of ``argv`` (default ``sys.argv[1:]``); returns the exit code.

    Bad input (DyngraspError) and the failures of the system or of an input file's
    contents (OSError, SQLite, JSON, Unicode, recursion) are one line on stderr and exit
    code 2."""
    import dyngrasp.bullet  # noqa: F401  (imports PyBullet quietly: stdout stays JSON)

    args = build_parser().parse_args(argv)
    try:
        args.fn(args)
    except DyngraspError as e:
        message = " ".join(str(e).split())
        sys.stderr.write(f"dyngrasp: error: {message}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("dyngrasp: interrupted\n")
        return 130
    except BrokenPipeError:
        sys.stderr.close()
        return 1
    except (OSError, sqlite3.Error, ValueError, RecursionError) as e:
        if isinstance(e, ValueError) and not isinstance(e, json.JSONDecodeError | UnicodeError):
            raise
        message = " ".join(failure_message(e, args).split())
        sys.stderr.write(f"dyngrasp: error: {message}\n")
        return 2
    return 0
