"""``dyngrasp build all``: every artifact a robot needs for its objects, in dependency order.

The steps (:func:`plan_steps`): the grasp database of each object
(:mod:`dyngrasp.grasps.build`), the robot's reachability map
(:mod:`dyngrasp.reachability.build`), then each object's motion-aware model
(:mod:`dyngrasp.quality.build`), which is trained on that object's grasp database. The
settings are the full ones (the paper's numbers) or, with ``quick``, the builders' quick
ones: a first version of every artifact in minutes, which every command can use.

**Resumable.** A step whose artifact is found (the package's, else the user's:
:func:`dyngrasp.files.find_artifact`) at the level asked or above (a full artifact serves
a quick request) is kept; a motion-aware model only while the grasp database it was
trained on is the one found now (its digest, in the model's sidecar). Every other step
is built, and each builder checkpoints its work in the cache as it goes, so ``build all``
run again after an interruption resumes inside the step it stopped in. The builds are
reproducible from their settings and seeds (each builder's own).

**Where.** Into the user's artifacts (:func:`dyngrasp.files.user_artifact_dir`); with
``ship``, full builds of dyngrasp's own robots and objects go into the package's data
instead, as the per-artifact ``dyngrasp build`` commands write them.

**One view.** Every builder reports to one :class:`BuildView`: the step, its bar, the
whole build's fraction and an estimate of the time left. The estimate starts from
:data:`UNIT_SECONDS` (per unit of each step's bars) and is scaled by the rate the build
has shown so far (seconds spent per estimated second done).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TextIO

from dyngrasp.errors import DyngraspError
from dyngrasp.files import DATA_DIR, user_artifact_dir

#: The step kinds, in dependency order, and the artifact folder each writes.
STEP_FOLDERS = {"grasps": "grasps", "reachability": "reachability", "motion-aware": "quality"}
#: Levels of an artifact: ``quick`` (the builders' quick settings) and ``full``.
LEVELS = ("quick", "full")
#: Estimated seconds per unit of each bar (sampled grasp candidate, floating-gripper
#: trial, motion attempt, reachability grid cell with an analytic or a numerical IK, per
#: 6 joints), from the shipped builds on one idle core of this machine; and each step's
#: fixed cost (processes, compilation, torch, training).
UNIT_SECONDS = {
    "grasp": 0.0035,
    "trial": 0.08,
    "attempt": 0.15,
    "cell_analytic": 7e-5,
    "cell_numeric": 1.2e-4,
}
FIXED_SECONDS = {"grasps": 3.0, "reachability": 15.0, "motion-aware": 10.0}
#: Training seconds of a motion-aware model (quick, full) on top of its attempts.
TRAIN_SECONDS = {"quick": 5.0, "full": 25.0}
#: The fraction of the estimated work done before the view trusts the rate it measures.
RATE_AFTER = 0.05


@dataclass(frozen=True)
class Step:
    """One artifact to have: ``kind`` (a key of :data:`STEP_FOLDERS`) of ``robot`` and,
    for grasps and motion-aware models, ``object``."""

    kind: str
    robot: str
    object: str | None = None

    @property
    def name(self) -> str:
        return f"{self.kind} {self.robot}" + (f"/{self.object}" if self.object else "")


def plan_steps(robot: str, objects: list[str]) -> list[Step]:
    """The steps of ``robot`` and ``objects`` in dependency order."""
    return [
        *(Step("grasps", robot, o) for o in objects),
        Step("reachability", robot),
        *(Step("motion-aware", robot, o) for o in objects),
    ]


def _plan_json(plan) -> dict:
    return json.loads(json.dumps(asdict(plan)))


def _sidecar(path: Path) -> dict | None:
    try:
        return json.loads(path.with_suffix(".json").read_text())
    except (OSError, ValueError):
        return None


def artifact_path(step: Step) -> Path:
    """Where ``step``'s artifact is found (shipped, else the user's; may not exist)."""
    if step.kind == "grasps":
        from dyngrasp.grasps.database import database_path

        return database_path(step.robot, step.object)
    if step.kind == "reachability":
        from dyngrasp.reachability.lookup import map_dir

        return map_dir(step.robot) / f"{step.robot}.npz"
    from dyngrasp.quality.model import weights_path

    return weights_path(step.robot, step.object)


def artifact_level(step: Step) -> tuple[str | None, str]:
    """The level (:data:`LEVELS`, or None) of ``step``'s artifact as found, and why: what
    was found, or what makes it unusable (missing, unreadable, trained on another
    grasp database, or built with settings neither level has)."""
    path = artifact_path(step)
    meta = _sidecar(path) if path.exists() else None
    if meta is None:
        return None, "missing"
    if step.kind == "grasps":
        from dyngrasp.grasps.build import FULL_PLAN, QUICK_PLAN

        plan = meta.get("plan")
        if plan == _plan_json(FULL_PLAN):
            return "full", str(path)
        if plan == _plan_json(QUICK_PLAN):
            return "quick", str(path)
        return None, f"{path} was built with other settings"
    if step.kind == "reachability":
        return ("quick" if meta.get("quick") else "full"), str(path)
    from dyngrasp.grasps.database import read_grasp_database
    from dyngrasp.quality.collect import database_digest

    try:
        digest = database_digest(read_grasp_database(step.robot, step.object).grasp_set)
    except DyngraspError:
        return None, "its grasp database is missing"
    if meta.get("database", {}).get("digest") != digest:
        return None, f"{path} was trained on another grasp database"
    return ("quick" if meta.get("quick") else "full"), str(path)


def serves(level: str | None, quick: bool) -> bool:
    """Does an artifact of ``level`` serve a build asked with ``quick``?"""
    return level == "full" or (quick and level == "quick")


def estimate(step: Step, quick: bool) -> tuple[float, dict[str, float]]:
    """The estimated seconds of building ``step`` and the seconds per unit of its bars."""
    level = "quick" if quick else "full"
    if step.kind == "grasps":
        from dyngrasp.grasps.build import FULL_PLAN, QUICK_PLAN

        plan = QUICK_PLAN if quick else FULL_PLAN
        trials, before = 0, 0
        for n, total in plan.stages:
            trials += min(n, plan.pool) * (total - before)
            before = total
        trials += plan.keep * plan.validation_trials
        units = {"grasp": UNIT_SECONDS["grasp"], "trial": UNIT_SECONDS["trial"]}
        work = plan.candidates * units["grasp"] + trials * units["trial"]
        return FIXED_SECONDS["grasps"] + work, units
    if step.kind == "reachability":
        from dyngrasp.reachability.build import CHUNK_POSITIONS
        from dyngrasp.reachability.grid import default_grid
        from dyngrasp.robots import get_robot

        spec = get_robot(step.robot)
        grid = default_grid(step.robot, quick)
        cell = (
            UNIT_SECONDS["cell_analytic"]
            if spec.ur_dh is not None
            else UNIT_SECONDS["cell_numeric"] * spec.dof / 6
        )
        per_chunk = CHUNK_POSITIONS * grid.n_azimuth * grid.n_elevation * grid.n_roll * cell
        return FIXED_SECONDS["reachability"] + grid.size * cell, {"chunk": per_chunk}
    from dyngrasp.quality.build import QUICK_COLLECT
    from dyngrasp.quality.collect import CollectConfig

    attempts = (QUICK_COLLECT if quick else CollectConfig()).n_attempts
    work = attempts * UNIT_SECONDS["attempt"] + TRAIN_SECONDS[level]
    return FIXED_SECONDS["motion-aware"] + work, {"attempt": UNIT_SECONDS["attempt"]}


@dataclass
class _ViewBar:
    """A bar of :class:`BuildView` (tqdm's ``update`` and ``close``)."""

    view: BuildView
    desc: str
    total: int
    done: int
    unit: str

    def update(self, n: int = 1) -> None:
        self.done += n
        self.view._advance(n * self.view._unit_s.get(self.unit, 0.0))

    def close(self) -> None:
        self.view._bar = None
        self.view.render()


@dataclass
class BuildView:
    """One progress line for a whole build (:class:`dyngrasp.jobs.ProgressView`).

    ``estimates`` the estimated seconds of each step to build (0 for steps kept). On a
    terminal the line is rewritten in place; elsewhere a line is printed when a step
    starts or ends and at most every ``every_s`` seconds. ``clock`` gives seconds."""

    estimates: list[float]
    stream: TextIO = field(default_factory=lambda: sys.stderr)
    every_s: float = 30.0
    clock: Callable[[], float] = time.monotonic
    names: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._step = -1
        self._done_s = 0.0  # estimated seconds done, of the steps built so far
        self._step_done_s = 0.0
        self._resumed_s = 0.0  # estimated seconds found done in checkpoints
        self._fixed_s = 0.0  # the current step's fixed cost, until its first bar
        self._started: float | None = None
        self._bar: _ViewBar | None = None
        self._unit_s: dict[str, float] = {}
        self._printed = -1e9
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    # ------------------------------------------------------------------ steps
    def begin(self, k: int, unit_s: dict[str, float], fixed_s: float) -> None:
        """Step ``k`` starts being built; ``unit_s`` its bars' seconds per unit,
        ``fixed_s`` its fixed cost (counted done when its first bar starts: the setup
        comes before)."""
        if self._started is None:
            self._started = self.clock()
        self._step, self._unit_s = k, unit_s
        self._step_done_s = 0.0
        self._fixed_s = fixed_s
        self.render(force=True)

    def end(self, k: int, status: str) -> None:
        """Step ``k`` is over (``status``: built or kept); its estimate counts as done."""
        self._done_s += self.estimates[k]
        self._step_done_s = 0.0
        self._step = k
        self.render(force=True, status=status)

    def bar(self, desc: str, total: int, initial: int, unit: str) -> _ViewBar:
        """A bar of the current step (:class:`dyngrasp.jobs.ProgressView`); the units
        done before (``initial``, resumed from checkpoints) count as done work."""
        self._bar = _ViewBar(self, desc, total, initial, unit)
        fixed, self._fixed_s = self._fixed_s, 0.0
        self._advance(fixed)
        self._advance(initial * self._unit_s.get(unit, 0.0), spent=False)
        return self._bar

    # ------------------------------------------------------------------ numbers
    def _advance(self, seconds: float, spent: bool = True) -> None:
        k = self._step
        cap = self.estimates[k] if 0 <= k < len(self.estimates) else 0.0
        self._step_done_s = min(cap, self._step_done_s + seconds)
        if not spent:
            self._resumed_s += seconds
        self.render()

    def fraction(self) -> float:
        """The fraction of the whole build's estimated seconds done."""
        total = sum(self.estimates)
        return 1.0 if total <= 0 else min(1.0, (self._done_s + self._step_done_s) / total)

    def seconds_left(self) -> float | None:
        """Seconds left: the estimated seconds left times the rate shown so far (real
        seconds per estimated second done this run, once :data:`RATE_AFTER` of the
        estimate or 10 s of it are done; 1 before); None before the build starts."""
        if self._started is None:
            return None
        total = sum(self.estimates)
        done = self._done_s + self._step_done_s
        worked = done - self._resumed_s
        elapsed = self.clock() - self._started
        rate = elapsed / worked if worked >= min(10.0, RATE_AFTER * total) else 1.0
        return max(0.0, (total - done) * rate)

    # ------------------------------------------------------------------ output
    def text(self, status: str | None = None) -> str:
        """The progress line."""
        n = len(self.estimates)
        k = self._step
        name = self.names[k] if 0 <= k < len(self.names) else ""
        part = f"[{k + 1}/{n}] {name}"
        if status:
            part += f": {status}"
        elif self._bar is not None:
            b = self._bar
            part += f" · {b.desc} {b.done}/{b.total} {b.unit}"
        left = self.seconds_left()
        eta = "" if left is None else f", about {_duration(left)} left"
        return f"build all: {part} · {100 * self.fraction():.0f}% done{eta}"

    def render(self, force: bool = False, status: str | None = None) -> None:
        now = self.clock()
        if not self._tty and not force and now - self._printed < self.every_s:
            return
        if self._tty and not force and now - self._printed < 0.2:
            return
        self._printed = now
        line = self.text(status)
        if self._tty:
            self.stream.write("\r\033[K" + line)
            if status:
                self.stream.write("\n")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def _duration(s: float) -> str:
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.1f} h"


def _out_dir(kind: str, ship: bool) -> Path:
    folder = STEP_FOLDERS[kind]
    return DATA_DIR / folder if ship else user_artifact_dir(folder)


def _run(step: Step, quick: bool, ship: bool, workers: int, view: BuildView) -> dict:
    """Build ``step``'s artifact; its builder's statistics."""
    from dyngrasp.robots import get_robot

    spec = get_robot(step.robot)
    out = _out_dir(step.kind, ship)
    if step.kind == "grasps":
        from dyngrasp.grasps.build import build_grasps

        s = build_grasps(spec, step.object, quick, workers, view, out)
        return {"path": s["path"], "bytes": s["size_bytes"], "stats": s}
    if step.kind == "reachability":
        from dyngrasp.reachability.build import build_reachability

        s = build_reachability(spec, quick, view, out, workers)
        return {"path": s["map"], "bytes": s["map_bytes"], "stats": s}
    from dyngrasp.quality.build import build_motion_aware

    s = build_motion_aware(
        spec, step.object, quick, workers, out_dir=out, progress=view, cache_attempts=True
    )
    return {"path": s["path"], "bytes": s["bytes"], "stats": s}


def build_all(
    robot: str,
    objects: list[str],
    quick: bool = False,
    ship: bool = False,
    workers: int = 1,
    stream: TextIO | None = None,
) -> dict:
    """Build (or keep) every artifact of ``robot`` for ``objects`` (module docstring);
    progress on ``stream`` (default stderr). Returns, per step, whether it was kept or
    built, the artifact's path, size (bytes), level and wall seconds, and the builder's
    statistics; and the total wall seconds."""
    if ship:
        from dyngrasp.objects import builtin_object_names
        from dyngrasp.robots import builtin_robot_names

        if quick:
            raise DyngraspError("--ship writes full builds only: drop --quick or --ship")
        foreign = [n for n in [robot] if n not in builtin_robot_names()]
        foreign += [o for o in objects if o not in builtin_object_names()]
        if foreign:
            raise DyngraspError(
                f"--ship writes dyngrasp's own robots and objects only, not {', '.join(foreign)}"
            )
    steps = plan_steps(robot, objects)
    levels = [artifact_level(s) for s in steps]
    needed = [not serves(level, quick) for level, _ in levels]
    # A motion-aware model is rebuilt when its grasp database is.
    for i, s in enumerate(steps):
        if s.kind == "motion-aware" and needed[steps.index(Step("grasps", robot, s.object))]:
            needed[i] = True
    estimates = [
        estimate(s, quick)[0] if need else 0.0 for s, need in zip(steps, needed, strict=True)
    ]
    view = BuildView(estimates, stream or sys.stderr, names=[s.name for s in steps])
    level_asked = "quick" if quick else "full"
    rows = []
    started = time.perf_counter()
    for k, step in enumerate(steps):
        level, found = artifact_level(step)
        if serves(level, quick):
            rows.append(
                {"step": step.name, "status": "kept", "level": level, "path": found}
                | {"bytes": Path(found).stat().st_size}
            )
            view.end(k, f"kept ({level}, {found})")
            continue
        view.begin(k, estimate(step, quick)[1], FIXED_SECONDS[step.kind])
        t0 = time.perf_counter()
        got = _run(step, quick, ship, workers, view)
        wall = time.perf_counter() - t0
        rows.append(
            {
                "step": step.name,
                "status": "built",
                "level": level_asked,
                "reason": found,
                "path": got["path"],
                "bytes": got["bytes"],
                "wall_s": round(wall, 1),
                "stats": got["stats"],
            }
        )
        view.end(k, f"built in {_duration(wall)}, {got['bytes'] / 1024:.0f} KiB")
    return {
        "robot": robot,
        "objects": list(objects),
        "quick": bool(quick),
        "ship": bool(ship),
        "steps": rows,
        "built": sum(r["status"] == "built" for r in rows),
        "kept": sum(r["status"] == "kept" for r in rows),
        "wall_s": round(time.perf_counter() - started, 1),
    }


__all__ = [
    "LEVELS",
    "BuildView",
    "Step",
    "artifact_level",
    "artifact_path",
    "build_all",
    "estimate",
    "plan_steps",
    "serves",
]
