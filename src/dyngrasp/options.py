"""Every trial option, declared once: name, type, default, unit, valid range and help.

The command line's flags, a sweep's grid and trial ids, the options kept with each result
row, the reports' protocol checks and :class:`TrialOptions` all derive from
:data:`OPTIONS`. Adding an option is one :class:`Option` here plus the code that reads it
from :class:`TrialOptions`.

Two kinds of option (``stage``):

* ``"trial"``: how a trial runs (the predictor, the clock, the pose sensor, ...): fields
  of :class:`TrialOptions`;
* ``"task"``: how a sweep's tasks are sampled (``speed_scale``, ``task_layout``): the task
  lines carry the result, so a trial never reads them;
* ``"preset"``: ``protocol``, which names a preset of the others (:data:`PROTOCOLS`) and
  is recorded with the results; a trial reads the values it stands for.

A *protocol* is a named set of option values; :func:`check_values` validates one, and
:func:`departures` says where a result row's options leave the defaults.
"""

from __future__ import annotations

import math
from argparse import ArgumentTypeError
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, make_dataclass
from typing import Any

from dyngrasp.errors import DyngraspError
from dyngrasp.objects.registry import MODEL_KINDS
from dyngrasp.physical import SLAB_SIZE_M, SOLVER_ITERATIONS
from dyngrasp.pipeline.clock import CLOCK_MODES, CYCLE_TRIGGERS, DEFAULT_CLOCK
from dyngrasp.pipeline.config import (
    CANGRASP_MODES,
    EXECUTIONS,
    FINAL_APPROACHES,
    GRASP_CHECKS,
    PICK_COSTS,
    RANK_CHARGES,
    SCENE_PADS,
    WAYPOINT_PLANNERS,
    ControllerConfig,
)
from dyngrasp.pipeline.rankers import MERGES
from dyngrasp.planning import CHOMP_STATES
from dyngrasp.quality.model import MODEL_PROTOCOLS

#: Task layouts (the ``task_layout`` option): "all-around", the paper's text; "original",
#: as the original code's task files (:mod:`dyngrasp.motions.scenarios`).
TASK_LAYOUTS = ("all-around", "original")

#: What knocking the target or an obstacle over does (the ``knock_over`` option).
KNOCK_OVERS = ("stop", "continue", "fall")

#: How the hold ends (the ``hold_end`` option, :mod:`dyngrasp.sim.judge`): once the target
#: has been held still for ``HOLD_SETTLED_S`` (the default), or after all of it.
HOLD_ENDS = ("settled", "full")

#: How the target rides the pad (the ``target_ride`` option, :mod:`dyngrasp.sim.ride`):
#: by friction on every step, or carried while nothing is near (the default).
TARGET_RIDES = ("contact", "kinematic")

#: What predicts the object in the sinusoid scenario (the ``sinusoid_prediction``
#: option): the trial's predictor, or the truth (the conveyor's future path).
SINUSOID_PREDICTIONS = ("predictor", "truth")

#: What the Kalman filter ``kf`` predicts in the circular scenario (the
#: ``circular_prediction`` option): the object's position, or its angle about the base
#: (the original's filter of that column, ``kf-angle``).
CIRCULAR_PREDICTIONS = ("predictor", "angle")


def _kf_tunings() -> Sequence[str]:
    from dyngrasp.prediction.factory import KF_TUNINGS

    return KF_TUNINGS


def _predictor_names() -> Sequence[str]:
    from dyngrasp.prediction.factory import PREDICTOR_NAMES

    return PREDICTOR_NAMES


def _method_names() -> Sequence[str]:
    from dyngrasp.pipeline.methods import METHODS

    return tuple(METHODS)


@dataclass(frozen=True)
class Option:
    """One trial option.

    ``choices`` (names, or a function returning them from their registry) or the bounds
    ``low`` / ``high`` (with ``*_inclusive``) say which values are valid; ``flag`` is the
    command-line flag when it is not ``--`` + the name with dashes. ``protocol``: a value
    off the default departs from the default protocol (False for a fidelity choice, such
    as the object models). ``always_in_id``: recorded in every sweep row and its trial id
    even at its default (the options every stored row has); any other option enters
    the id only off its default, so adding an option keeps every stored id.
    ``controller``: the option is the :class:`~dyngrasp.pipeline.config.ControllerConfig`
    field of the same name (whose default it takes). ``bounds_from``: where the bounds
    come from (shown in the help). ``applies_when``: ``(option, values)``, the option
    does something only while that other option has one of ``values``; given on the
    command line with any other, it is refused (:func:`inert_options`).
    """

    name: str
    type: type
    default: Any
    help: str
    unit: str = ""
    choices: Sequence[str] | Callable[[], Sequence[str]] | None = None
    low: float | None = None
    high: float | None = None
    low_inclusive: bool = True
    high_inclusive: bool = True
    flag: str | None = None
    stage: str = "trial"
    protocol: bool = True
    always_in_id: bool = False
    controller: bool = False
    bounds_from: str = ""
    applies_when: tuple[str, tuple[str, ...]] | None = None

    @property
    def cli_flag(self) -> str:
        return self.flag or "--" + self.name.replace("_", "-")

    def names(self) -> Sequence[str] | None:
        """The valid values of a named option (None for a number)."""
        return self.choices() if callable(self.choices) else self.choices

    def problem(self, value: Any) -> str | None:
        """Why ``value`` is not valid for this option, or None if it is."""
        names = self.names()
        if names is not None:
            if value not in names:
                return f"unknown value {value!r}: choose one of {', '.join(names)}"
            return None
        if isinstance(value, bool) or not isinstance(value, int | float):
            return f"must be a number, got {value!r}"
        if not math.isfinite(value):
            return f"must be finite, got {value}"
        if self.low is not None and not (
            value >= self.low if self.low_inclusive else value > self.low
        ):
            return f"must be {'>=' if self.low_inclusive else '>'} {self.low:g}, got {value:g}"
        if self.high is not None and not (
            value <= self.high if self.high_inclusive else value < self.high
        ):
            return f"must be {'<=' if self.high_inclusive else '<'} {self.high:g}, got {value:g}"
        return None

    def parse(self, text: str) -> Any:
        """The value of ``text`` (a command-line word), for argparse's ``type=``: an
        ``ArgumentTypeError`` naming the problem if it is not valid."""
        try:
            value = self.type(text)
        except ValueError:
            kind = {int: "an integer", float: "a number"}.get(self.type, self.type.__name__)
            raise ArgumentTypeError(f"must be {kind}, got {text!r}") from None
        problem = self.problem(value)
        if problem is not None:
            raise ArgumentTypeError(problem)
        return value

    def describe(self) -> str:
        """The option's help with its unit, valid values and default."""
        names = self.names()
        valid = f"{', '.join(names)}" if names is not None else self._range()
        unit = f" ({self.unit})" if self.unit else ""
        why = f" ({self.bounds_from})" if self.bounds_from else ""
        return f"{self.help}{unit}; {valid}{why}; default {self.default}"

    def _range(self) -> str:
        lo = "[" if self.low_inclusive else "("
        hi = "]" if self.high_inclusive else ")"
        a = "-inf" if self.low is None else f"{self.low:g}"
        b = "inf" if self.high is None else f"{self.high:g}"
        return f"in {lo}{a}, {b}{hi}"


METHOD = Option(
    "method",
    str,
    "rm",
    "grasp method (Table I of the paper and beyond)",
    choices=_method_names,
)
"""The method a trial runs: a grid dimension of sweeps, so kept apart from :data:`OPTIONS`
(the trial id has it on its own)."""

_POSITIVE = {"low": 0.0, "low_inclusive": False}
_NONNEGATIVE = {"low": 0.0}

OPTIONS: tuple[Option, ...] = (
    Option("predictor", str, "kf", "motion predictor", choices=_predictor_names, always_in_id=True),
    Option(
        "clock",
        str,
        DEFAULT_CLOCK,
        "computation clock: budget charges the paper's fixed costs, measured the wall time",
        choices=CLOCK_MODES,
        always_in_id=True,
    ),
    Option(
        "clock_scale",
        float,
        1.0,
        "multiplies the measured clock's wall times",
        always_in_id=True,
        high=100.0,
        bounds_from="100: a controller a hundred times slower than this machine",
        applies_when=("clock", ("measured",)),
        **_POSITIVE,
    ),
    Option(
        "cycle_on",
        str,
        CYCLE_TRIGGERS[0],
        "when the next control cycle starts: ready as soon as the last one's computation is"
        " charged, observation also not before a new pose frame",
        choices=CYCLE_TRIGGERS,
    ),
    Option(
        "object_kind",
        str,
        "mesh",
        "YCB meshes or procedural stand-ins",
        choices=MODEL_KINDS,
        flag="--objects",
        protocol=False,
        always_in_id=True,
    ),
    Option(
        "pose_rate_hz",
        float,
        5.0,
        "pose sensor frame rate",
        unit="Hz",
        high=240.0,
        bounds_from="240 Hz: the physics step rate, one frame per step",
        **_POSITIVE,
    ),
    Option(
        "pose_noise_mm",
        float,
        0.0,
        "pose position noise, std per axis",
        unit="mm",
        high=1000.0,
        bounds_from="1 m: more than every robot's reach, 0.855 m at most",
        **_NONNEGATIVE,
    ),
    Option(
        "pose_noise_deg",
        float,
        0.0,
        "pose rotation noise, std per axis",
        unit="deg",
        high=180.0,
        bounds_from="180 deg: the largest rotation",
        **_NONNEGATIVE,
    ),
    Option(
        "pose_latency_ms",
        float,
        0.0,
        "pose capture-to-controller latency",
        unit="ms",
        high=10_000.0,
        bounds_from="10 s: a tenth of the longest paper trial, 1 m at 0.01 m/s",
        **_NONNEGATIVE,
    ),
    Option(
        "pose_dropout",
        float,
        0.0,
        "probability a pose frame is lost",
        low=0.0,
        high=1.0,
        high_inclusive=False,
    ),
    Option(
        "speed_scale",
        float,
        1.0,
        "multiplies every sampled conveyor speed",
        stage="task",
        low=0.1,
        high=10.0,
        bounds_from="the paper's 0.01-0.05 m/s scaled stay within the task lines' "
        "0.001-0.5 m/s, dyngrasp.motions.task.SPEED_LIMITS_MPS",
    ),
    Option(
        "task_layout",
        str,
        TASK_LAYOUTS[0],
        "where paths are placed: theta all around the base (the paper's text), or as the "
        "original code's task files (UR5 linear paths on the hand's side of the base, Mico "
        "within +-60 deg; z motion's heights up to 0.30 m)",
        choices=TASK_LAYOUTS,
        stage="task",
    ),
    Option(
        "arm_limits",
        str,
        "rated",
        "joint velocity and acceleration limits the arm moves at: the robot's rated ones, "
        "or as the original system executed (UR5 0.1 x rated, Mico 0.35 rad/s; 1 rad/s^2)",
        choices=("rated", "original"),
    ),
    Option(
        "cangrasp",
        str,
        ControllerConfig.cangrasp,
        "CANGRASP: end effector within 1.1 b and 20 deg of the planned grasp (the paper); "
        "that or every joint near the planned pre-grasp IK (the original code); or within "
        "1.1 b of the pre-grasp",
        choices=CANGRASP_MODES,
        controller=True,
    ),
    Option(
        "rank_charge",
        str,
        ControllerConfig.rank_charge,
        "which rankings the budget clock charges 0.135 s: those that score grasps, or every "
        "one, the random draw included (the original)",
        choices=RANK_CHARGES,
        controller=True,
    ),
    Option(
        "pick_cost",
        str,
        ControllerConfig.pick_cost,
        "PICKGRASP's joint-space cost from the arm: to the pre-grasp IK, or to the "
        "pre-grasp plus to the grasp IK (the original)",
        choices=PICK_COSTS,
        controller=True,
    ),
    Option(
        "plan_checks",
        int,
        ControllerConfig.plan_checks,
        "the planner's budget per cycle: configurations one plan checks at most (a few us "
        "each), where a cycle that runs out says plan_unfinished and the arm goes on with "
        "its previous trajectory; 0: no cap",
        low=0,
        high=10**9,
        bounds_from="a count of collision checks; 0 lifts the cap",
        controller=True,
    ),
    Option(
        "lazy_plan_m",
        float,
        ControllerConfig.lazy_plan_m,
        "the original code's lazy replanning: no motion plan in a cycle while the hand is "
        "farther than this (m) from the pre-grasp of the same grasp, its trajectory still "
        f"running and the object moved under {ControllerConfig.lazy_travel_m} m since the "
        "last plan; 0: plan every cycle (the paper's Algorithm 1)",
        low=0.0,
        high=10.0,
        bounds_from="a distance in m; 0 turns it off",
        controller=True,
    ),
    Option(
        "grasp_check",
        str,
        ControllerConfig.grasp_check,
        "what PICKGRASP checks the open hand at a grasp against: the target's own shape, "
        "its planning stand-in (boxes and cylinders containing it), or nothing (the "
        "original)",
        choices=GRASP_CHECKS,
        controller=True,
    ),
    Option(
        "scene_pad",
        str,
        ControllerConfig.scene_pad,
        "where the planning scene puts the pad: under the predicted object, or as the "
        "original code did (at its floor rest height while a Kalman filter predicts, "
        "whatever height the z motion has raised it to)",
        choices=SCENE_PADS,
        controller=True,
    ),
    Option(
        "final_approach",
        str,
        ControllerConfig.final_approach,
        "the final approach: a Cartesian path in the object's predicted frame that follows "
        "it while closing, or the original's joint-linear move to the grasp predicted 1 s "
        "ahead",
        choices=FINAL_APPROACHES,
        controller=True,
    ),
    Option(
        "execution",
        str,
        ControllerConfig.execution,
        "how planned motions run: retimed time-optimally from the arm's velocity, or as the "
        "original played its planner's waypoints (OMPL's interpolation, MoveIt's time "
        "parameterisation, one target per physics step, each segment a step short)",
        choices=EXECUTIONS,
        controller=True,
    ),
    Option(
        "waypoint_planner",
        str,
        ControllerConfig.waypoint_planner,
        "under execution waypoints, whose waypoints are played: ompl, the path's vertices "
        f"interpolated as OMPL did, chomp, CHOMP's {CHOMP_STATES} states per plan, or "
        "original, the planner of the robot's original Table I (UR5 ompl, Mico chomp)",
        choices=WAYPOINT_PLANNERS,
        controller=True,
    ),
    Option(
        "rm_merge",
        str,
        MERGES[0],
        "how rm merges its reachability and motion-aware rankings: in turn until 10 "
        "distinct grasps, or as the original did, the top 5 of each, the motion-aware "
        "ones only above 0.5 (fewer than 10 where they overlap)",
        choices=MERGES,
    ),
    Option(
        "motion_model",
        str,
        MODEL_PROTOCOLS[0],
        "whose attempts the motion-aware models that rank were trained on: paper, the "
        "paper's data protocol (the hand from the pre-grasp straight to the grasp while the "
        "object moves on), or dyngrasp, the approach the controller executes after the "
        "tracking traces measured in trials (built by `dyngrasp build motion-aware "
        "--data-protocol dyngrasp`)",
        choices=MODEL_PROTOCOLS,
    ),
    Option(
        "kf_tuning",
        str,
        "tuned",
        "the Kalman filter's noise settings (predictor kf): tuned on conveyor tracks, or "
        "the original's",
        choices=_kf_tunings,
        applies_when=("predictor", ("kf",)),
    ),
    Option(
        "ablation_base",
        str,
        "rm",
        "the method the ablations noseed and nopred take a part from: rm (the paper's text, "
        "its best model), or reach (the original's run scripts)",
        choices=("rm", "reach"),
    ),
    Option(
        "slab_width_m",
        float,
        SLAB_SIZE_M[1],
        "the top slab's width across the path (the paper's text: 0.10 m; the original's "
        "code built 0.08 m)",
        unit="m",
        low=0.02,
        high=0.5,
        bounds_from="from a 2 cm strip to half a metre, wider than any path's reach",
    ),
    Option(
        "knock_over",
        str,
        KNOCK_OVERS[0],
        "what knocking the target or an obstacle over does: ends the trial as a failure; the "
        "trial goes on and is judged by its final lift; or it goes on until the target, "
        "while tracked, falls 3 cm below where it rested (the original's test, relative to "
        "the pad here), which ends it as knocked over",
        choices=KNOCK_OVERS,
    ),
    Option(
        "hold_end",
        str,
        HOLD_ENDS[0],
        "when the 2 s hold after the lift ends: once the target has been held still in "
        "the hand for 0.25 s (between both fingers, touching only the robot, 3 cm above "
        "the highest the pad reaches before the hold's end, moving with the hand, the arm "
        "and fingers at rest), a success then (one that a later turn in the fingers "
        "would have undone in 3 of 13,720 Table I trials); or after all of it (the "
        "original)",
        choices=HOLD_ENDS,
    ),
    Option(
        "sinusoid_prediction",
        str,
        "predictor",
        "what predicts the object in the sinusoid scenario: the trial's predictor, or the "
        "conveyor's true future path (the original's runs of that column; privileged); "
        "nopred predicts nothing either way",
        choices=SINUSOID_PREDICTIONS,
    ),
    Option(
        "circular_prediction",
        str,
        "predictor",
        "what the Kalman filter kf predicts in the circular scenario: the object's "
        "position, or its angle about the robot's base on a circle of the first "
        "observation's radius (the original's filter of that column, kf-angle; it "
        "knows the motion's centre)",
        choices=CIRCULAR_PREDICTIONS,
    ),
    Option(
        "target_ride",
        str,
        "kinematic",
        "how the target rides the pad: held by friction on every physics step, or carried "
        "rigidly while no other body is within 2.5 cm of it (its pad contact out of the "
        "solver: faster, outcomes within noise in paired trials; docs/results/target_ride, "
        "docs/results/speed_0.10)",
        choices=TARGET_RIDES,
        protocol=False,
    ),
    Option(
        "solver_iterations",
        int,
        SOLVER_ITERATIONS,
        "the physics' constraint-solver iterations per step, at most (it stops earlier "
        "once converged): fewer is faster, mostly while the hand holds the object, and "
        "loses held objects to slip (50: 10 trials gained, 31 lost of 373 paired; "
        "docs/results/speed_0.10)",
        low=1,
        high=1000,
        bounds_from="PyBullet needs at least one; past 1000 nothing converges further",
        protocol=False,
    ),
    Option(
        "protocol",
        str,
        "dyngrasp",
        "a named preset of the options above (PROTOCOLS): dyngrasp, or paper (the "
        "original's execution); options given with it override the preset",
        choices=lambda: tuple(PROTOCOLS),
        stage="preset",
    ),
)

PROTOCOLS: dict[str, dict[str, Any]] = {
    "dyngrasp": {},
    "paper": {
        "task_layout": "original",
        "arm_limits": "original",
        "cangrasp": "grasp-or-joints",
        "rank_charge": "every",
        "pick_cost": "both",
        "final_approach": "joint-linear",
        "execution": "waypoints",
        "waypoint_planner": "original",
        "rm_merge": "halves",
        "kf_tuning": "original",
        "ablation_base": "reach",
        "knock_over": "fall",
        "hold_end": "full",
    },
}
"""Each protocol's option values off the defaults (``protocol`` itself excepted):
``dyngrasp`` is the defaults; ``paper`` executes as the original system did where the
paper is silent (``REFERENCE.md``, "How the original executed motions")."""

_BY_NAME = {o.name: o for o in OPTIONS}


def option(name: str) -> Option:
    """The option called ``name``."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise DyngraspError(
            f"unknown trial option {name!r}: choose one of {', '.join(_BY_NAME)}"
        ) from None


def defaults(stage: str | None = None) -> dict[str, Any]:
    """Every option's default (of one ``stage`` if given)."""
    return {o.name: o.default for o in OPTIONS if stage is None or o.stage == stage}


def check_values(values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` (a protocol, a sweep's options) validated: DyngraspError on an unknown
    option or an invalid value; returns them as a plain dict."""
    for name, value in values.items():
        problem = option(name).problem(value)
        if problem is not None:
            raise DyngraspError(f"trial option {name}: {problem}")
    return dict(values)


def complete(values: Mapping[str, Any]) -> dict[str, Any]:
    """Every option's value: ``values`` over the defaults."""
    return {**defaults(), **check_values(values)}


def id_options(values: Mapping[str, Any]) -> dict[str, Any]:
    """The options kept with a sweep row and hashed into its trial id: those recorded
    always, and every other one that is off its default."""
    full = complete(values)
    return {o.name: full[o.name] for o in OPTIONS if o.always_in_id or full[o.name] != o.default}


def trial_values(values: Mapping[str, Any]) -> dict[str, Any]:
    """The ``"trial"``-stage options of ``values`` (what :class:`TrialOptions` takes)."""
    return {k: v for k, v in values.items() if option(k).stage == "trial"}


def preset(protocol: str) -> dict[str, Any]:
    """Every option's value under ``protocol`` (a :data:`PROTOCOLS` name)."""
    problem = option("protocol").problem(protocol)
    if problem is not None:
        raise DyngraspError(f"trial option protocol: {problem}")
    return {**defaults(), **PROTOCOLS[protocol], "protocol": protocol}


def protocol_name(values: Mapping[str, Any] | None) -> str:
    """The protocol options ``values`` name (absent: the default, ``dyngrasp``), whether
    or not they depart from its preset."""
    return (values or {}).get("protocol", option("protocol").default)


def with_protocol(values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` over the preset of their ``protocol`` (default ``dyngrasp``): what a
    command line's options mean, every option given."""
    return {**preset(protocol_name(values)), **check_values(values)}


def inert_options(given: Mapping[str, Any], values: Mapping[str, Any]) -> list[str]:
    """The options of ``given`` (those named on a command line) that do nothing under
    ``values`` (every option's value): each as a sentence naming it, the option it
    depends on and the fix. Empty when every given option has an effect."""
    out = []
    for name in given:
        o = option(name)
        if o.applies_when is None:
            continue
        other, needed = o.applies_when
        if values[other] not in needed:
            flag = option(other).cli_flag
            out.append(
                f"{o.cli_flag} does nothing with {flag} {values[other]}: it applies only with "
                f"{flag} {' or '.join(needed)} (drop {o.cli_flag} or give {flag} {needed[0]})"
            )
    return out


def departures(values: Mapping[str, Any] | None) -> set[str]:
    """The protocol options whose value in ``values`` (absent: the default) is off the
    preset of their ``protocol`` (absent: ``dyngrasp``); options unknown to this version
    count as departures."""
    values = dict(values or {})
    out = {k for k in values if k not in _BY_NAME}
    name = protocol_name(values)
    if name not in PROTOCOLS:
        return out | {"protocol"}
    base = preset(name)
    return out | {
        o.name for o in OPTIONS if o.protocol and values.get(o.name, o.default) != base[o.name]
    }


def protocol_of(values: Mapping[str, Any] | None) -> str | None:
    """The protocol a result row's options (``values``) ran, or None where they depart
    from its preset (a factor study, not a protocol's table)."""
    return None if departures(values) else protocol_name(values)


def _perception(self):
    """The pose sensor these options describe (SI units)."""
    from dyngrasp.sim.perception import PerceptionSpec

    return PerceptionSpec(
        rate_hz=self.pose_rate_hz,
        noise_m=self.pose_noise_mm / 1e3,
        noise_rad=math.radians(self.pose_noise_deg),
        latency_s=self.pose_latency_ms / 1e3,
        dropout=self.pose_dropout,
    )


def _controller(self) -> dict[str, Any]:
    """The :class:`~dyngrasp.pipeline.config.ControllerConfig` fields these options set."""
    return {o.name: getattr(self, o.name) for o in OPTIONS if o.controller}


def _post_init(self) -> None:
    problem = METHOD.problem(self.method)
    if problem is not None:
        raise DyngraspError(f"method: {problem}")
    check_values({o.name: getattr(self, o.name) for o in OPTIONS if o.stage == "trial"})


def _options(self) -> dict[str, Any]:
    """The trial-stage option values as a dict (no method, no video)."""
    return {o.name: getattr(self, o.name) for o in OPTIONS if o.stage == "trial"}


TrialOptions = make_dataclass(
    "TrialOptions",
    [("method", str, field(default=METHOD.default))]
    + [(o.name, o.type, field(default=o.default)) for o in OPTIONS if o.stage == "trial"]
    + [("video", str | None, field(default=None))],
    frozen=True,
    namespace={
        "__doc__": "How to run a trial (not what the trial is: that is the task): the "
        "method, every trial-stage option of :data:`OPTIONS` (validated), and where to "
        "write a video (None: no video).",
        "__module__": __name__,
        "__post_init__": _post_init,
        "perception": _perception,
        "controller": _controller,
        "options": _options,
    },
)
