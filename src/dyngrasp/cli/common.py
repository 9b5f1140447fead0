"""What every command shares: the parser class whose errors are one line and exit 2,
printing (JSON with ``--json``), argument types, name lists (``a,b`` or ``all``), the
trial-option flags of :data:`dyngrasp.options.OPTIONS`, the writable-path check, and the
check that a robot has the shipped artifacts a command loads.

Nothing here imports more than ``argparse`` and :mod:`dyngrasp.options` at import time;
the registries are imported when a name is resolved.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from dyngrasp.errors import DyngraspError
from dyngrasp.options import METHOD, OPTIONS, Option, inert_options, with_protocol

#: The largest task index, task count or trial count a command accepts.
MAX_COUNT = 1_000_000


class CliParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message: str) -> None:
        sys.stderr.write(f"dyngrasp: error: {message} (see --help)\n")
        raise SystemExit(2)


def note(message: str) -> None:
    """One line on stderr that is not an error (stdout stays the command's output)."""
    sys.stderr.write(f"dyngrasp: note: {message}\n")


def print_result(obj: Any, as_json: bool, text: str | None = None) -> None:
    """``obj`` as indented JSON with ``--json`` (or when there is no ``text``), else ``text``."""
    if as_json or text is None:
        print(json.dumps(obj, indent=2))
    else:
        print(text)


def add_json(p: argparse.ArgumentParser, always: bool = False) -> None:
    """The ``--json`` flag; ``always``: the command prints JSON either way."""
    help_ = "print JSON (the output is JSON anyway)" if always else "print JSON"
    p.add_argument("--json", action="store_true", help=help_)


# ---------------------------------------------------------------------------- types
def count(s: str) -> int:
    """A positive integer of at most :data:`MAX_COUNT` (a task or trial count)."""
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {s!r}") from None
    if not 0 < v <= MAX_COUNT:
        raise argparse.ArgumentTypeError(
            f"must be a positive integer (at most {MAX_COUNT:,}), got {s}"
        )
    return v


def index(s: str) -> int:
    """An index in [0, :data:`MAX_COUNT`)."""
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {s!r}") from None
    if not 0 <= v < MAX_COUNT:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, {MAX_COUNT:,}), got {s}")
    return v


def seed(s: str) -> int:
    """A random seed: an integer in [0, 2**63) (:data:`dyngrasp.motions.task.SEED_LIMIT`).
    Sampling one task costs the same whatever its seed, so any seed in range is answered
    at once."""
    from dyngrasp.motions.task import SEED_LIMIT

    what = "an integer in [0, 2**63)"
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {what}, got {s[:40]!r}") from None
    if not 0 <= v < SEED_LIMIT:
        raise argparse.ArgumentTypeError(f"must be {what}, got {s[:40]}")
    return v


def positive_int(s: str) -> int:
    """An integer > 0."""
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {s!r}") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {s}")
    return v


def _float(s: str, ok: Callable[[float], bool], what: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number {what}, got {s!r}") from None
    if not ok(v):
        raise argparse.ArgumentTypeError(f"must be a number {what}, got {s}")
    return v


def positive_float(s: str) -> float:
    """A finite number > 0."""
    return _float(s, lambda v: 0 < v < float("inf"), "> 0")


def nonnegative_float(s: str) -> float:
    """A finite number >= 0."""
    return _float(s, lambda v: 0 <= v < float("inf"), ">= 0")


def add_wall_limit(p: argparse.ArgumentParser, then: str) -> None:
    """``--wall-limit-s``: seconds of wall time a trial may take, default
    :data:`dyngrasp.bench.runner.DEFAULT_WALL_LIMIT_S`; ``then`` says what happens after."""
    from dyngrasp.bench.runner import DEFAULT_WALL_LIMIT_S

    p.add_argument(
        "--wall-limit-s",
        type=positive_float,
        default=DEFAULT_WALL_LIMIT_S,
        help=f"wall-time limit per trial, s: after it {then}; default {DEFAULT_WALL_LIMIT_S:g}",
    )


# ---------------------------------------------------------------------------- trial options
def add_option(p: argparse.ArgumentParser, o: Option, default: Any = None) -> None:
    """The flag of option ``o``: its flag, parser (:meth:`Option.parse`, whose
    ArgumentTypeError argparse reports as one line naming the flag) and help; absent, it
    is ``default`` (None: not given, so the protocol's preset decides)."""
    p.add_argument(
        o.cli_flag,
        dest=o.name,
        type=o.parse,
        default=default,
        metavar=o.cli_flag.removeprefix("--").upper().replace("-", "_"),
        help=literal_help(o.describe()),
    )


def literal_help(text: str) -> str:
    """``text`` as an argparse help string that prints as written: argparse expands
    ``%(name)s`` in help, so a literal ``%`` is doubled."""
    return text.replace("%", "%%")


def add_trial_options(p: argparse.ArgumentParser, method: bool = True) -> None:
    """``--method`` (:data:`~dyngrasp.options.METHOD`, unless ``method`` is False) and the
    flag of every option of :data:`~dyngrasp.options.OPTIONS`."""
    if method:
        add_option(p, METHOD, default=METHOD.default)
    for o in OPTIONS:
        add_option(p, o)


def option_values(a: argparse.Namespace) -> dict[str, Any]:
    """Every trial option's value (by name): the flags given, over the preset of
    ``--protocol`` (:func:`~dyngrasp.options.with_protocol`); DyngraspError if a flag
    given does nothing under the others (:func:`~dyngrasp.options.inert_options`)."""
    given = {o.name: getattr(a, o.name) for o in OPTIONS if getattr(a, o.name, None) is not None}
    values = with_protocol(given)
    inert = inert_options(given, values)
    if inert:
        raise DyngraspError(inert[0])
    return values


# ---------------------------------------------------------------------------- names
def names_arg(text: str, known: Sequence[str], what: str, all_: Sequence[str] | None = None):
    """The names in ``text``: one name, a comma list, or ``all`` (``all_``, default every
    name in ``known``); DyngraspError naming the first unknown one and the choices."""
    if text == "all":
        return list(all_ if all_ is not None else known)
    names = text.split(",")
    for n in names:
        if n not in known:
            raise DyngraspError(f"unknown {what} {n!r}: choose one of {', '.join(known)} or all")
    return names


def robot_choices() -> list[str]:
    """Every registered robot (:func:`dyngrasp.robots.robot_names`)."""
    from dyngrasp.robots import robot_names

    return robot_names()


def robots_arg(text: str) -> list[str]:
    """Robots of ``--robot``: a name, a comma list, or ``all`` (every registered robot)."""
    return names_arg(text, robot_choices(), "robot")


def robot_arg(text: str) -> str:
    """One registered robot's name."""
    choices = robot_choices()
    if text not in choices:
        raise DyngraspError(f"unknown robot {text!r}: choose one of {', '.join(choices)}")
    return text


def objects_arg(text: str) -> list[str]:
    """Objects of ``--object``: a name, a comma list, or ``all`` (the whole registry)."""
    from dyngrasp.objects import object_names

    return names_arg(text, object_names(), "object")


def scenarios_arg(text: str) -> list[str]:
    """Scenarios of ``--scenario``: a name, a comma list, or ``all``."""
    from dyngrasp.motions import scenario_names

    return names_arg(text, scenario_names(), "scenario")


def check_writable(path: str, flag: str = "--out") -> None:
    """DyngraspError unless the file ``path`` (given with ``flag``) can be written: not
    a directory, not an existing file that cannot be written, in an existing writable
    directory. Checked before any work starts, so nothing runs for an output that would
    fail at the end."""
    p = Path(path).expanduser()
    if p.is_dir():
        raise DyngraspError(f"cannot write {flag} {path}: it is a directory (give a file name)")
    if p.exists() and not os.access(p, os.W_OK):
        raise DyngraspError(f"cannot write {flag} {path}: the file is not writable")
    d = p.resolve().parent
    if not d.is_dir():
        raise DyngraspError(f"cannot write {flag} {path}: directory {d} does not exist")
    if not os.access(d, os.W_OK):
        raise DyngraspError(f"cannot write {flag} {path}: directory {d} is not writable")


def check_out_dir(path: str, flag: str = "--out") -> None:
    """DyngraspError unless ``path`` (given with ``flag``) is a writable directory or can
    be created as one: every existing part of it must be a directory, and the nearest
    existing one writable."""
    p = Path(path).expanduser().resolve()
    probe = p
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise DyngraspError(
            f"cannot write into {flag} {path}: {probe} is a file, not a directory "
            "(give a directory)"
        )
    if not os.access(probe, os.W_OK):
        raise DyngraspError(f"cannot write into {flag} {path}: {probe} is not writable")


def check_readable(path: str, flag: str, what: str) -> None:
    """DyngraspError unless ``path`` (given with ``flag``) is an existing regular file
    that can be read; ``what`` names it (``"task file"``)."""
    p = Path(path).expanduser()
    if not p.exists():
        raise DyngraspError(f"{flag} {path}: no such {what}")
    if not p.is_file():
        raise DyngraspError(f"{flag} {path}: not a file (give a {what})")
    if not os.access(p, os.R_OK):
        raise DyngraspError(f"{flag} {path}: the {what} is not readable")


# ---------------------------------------------------------------------------- artifacts
def method_needs(method: str) -> set[str]:
    """The shipped artifacts a trial of ``method`` loads (:attr:`Method.loads`)."""
    from dyngrasp.pipeline.methods import get_method

    return get_method(method).loads


def _some(what: str, absent: Sequence[str], objects: Sequence[str]) -> str:
    """``the <what>`` when every object lacks one, else ``the <what> of a, b``."""
    return f"the {what}" if len(absent) == len(objects) else f"the {what} of {', '.join(absent)}"


def missing_artifacts(
    robot: str, needs: Iterable[str], objects: Sequence[str], motion_model: str = "paper"
) -> list[str]:
    """What of ``needs`` (artifact names) neither the package ships nor the user built for
    ``robot`` and ``objects`` (the motion-aware models of ``motion_model``'s protocol),
    each as a phrase, and last the command that builds them
    (:func:`dyngrasp.files.build_command`); empty when nothing is missing."""
    from dyngrasp.files import build_command

    needs = set(needs)
    out = []
    lacking: list[str] = []
    if "grasps" in needs:
        from dyngrasp.grasps.database import database_path

        absent = [o for o in objects if not database_path(robot, o).exists()]
        if absent:
            out.append(_some("grasp databases", absent, objects))
            lacking += absent
    if "reachability" in needs:
        from dyngrasp.reachability.lookup import map_dir
        from dyngrasp.reachability.sdf import map_paths

        if not all(p.exists() for p in map_paths(map_dir(robot), robot)):
            out.append("the reachability map")
    extra = []
    if "motion-aware" in needs:
        from dyngrasp.quality.model import model_build_command, weights_path

        absent = [o for o in objects if not weights_path(robot, o, protocol=motion_model).exists()]
        if absent and motion_model == "paper":
            out.append(_some("motion-aware models", absent, objects))
            lacking += absent
        elif absent:
            command = model_build_command(robot, ",".join(absent), motion_model)
            extra.append(
                f"{_some(f'{motion_model} motion-aware models', absent, objects)}: build "
                f"{'it' if len(absent) == 1 else 'them'} with {command}"
            )
    if out:
        names = list(dict.fromkeys(lacking))
        which = ",".join(names) if names and len(names) < len(objects) else None
        if which is None and len(objects) == 1:
            which = objects[0]
        out.append(f"build {'it' if len(out) == 1 else 'them'} with {build_command(robot, which)}")
    return out + extra


def unsimulable(robot: str) -> list[str]:
    """Why trials cannot run ``robot`` at all, as :func:`missing_artifacts` phrases it
    (empty when they can): its collision model (the planner's sphere cover of its URDF,
    :func:`dyngrasp.planning.spheres.robot_shapes`) cannot be built. Checked before the
    first trial, so no trial records the failure."""
    from dyngrasp.planning.spheres import robot_shapes
    from dyngrasp.robots import get_robot

    try:
        robot_shapes(get_robot(robot))
    except DyngraspError as e:
        return [f"a collision model trials can use ({e})"]
    return []


def robots_with_artifacts(text: str, needs: Callable[[str], list[str]], command: str) -> list[str]:
    """The robots of ``--robot`` ``text`` for a command that loads shipped artifacts.

    ``needs(robot)`` says what ``robot`` lacks (:func:`missing_artifacts`). A named robot
    that lacks something is a DyngraspError saying what and how to build it; ``all`` is
    every registered robot that lacks nothing, the others named in a note on stderr (a
    DyngraspError when none is left)."""
    robots = robots_arg(text)
    lacking = {r: m for r in robots if (m := needs(r))}
    if text != "all":
        if lacking:
            r, m = next(iter(lacking.items()))
            raise DyngraspError(f"{r} lacks what {command} loads: {'; '.join(m)}")
        return robots
    kept = [r for r in robots if r not in lacking]
    if not kept:
        raise DyngraspError(
            f"no registered robot has what {command} loads: "
            + "; ".join(f"{r} lacks {', '.join(m)}" for r, m in lacking.items())
        )
    if lacking:
        note(
            f"--robot all runs {', '.join(kept)}; skipped "
            + "; ".join(f"{r}, which lacks {', '.join(m)}" for r, m in lacking.items())
        )
    return kept
