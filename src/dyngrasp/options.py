"""Every trial option, declared once: name, type, default, unit, valid range and help.

The command line's flags, a sweep's grid and trial ids, the options kept with each result
row, the reports' protocol checks and :class:`TrialOptions` all derive from
:data:`OPTIONS`. Adding an option is one :class:`Option` here plus the code that reads it
from :class:`TrialOptions`.

Two kinds of option (``stage``):

* ``"trial"``: how a trial runs (the predictor, the clock, the pose sensor, ...): fields
  of :class:`TrialOptions`;
* ``"task"``: how a sweep's tasks are sampled (``speed_scale``): the task lines carry the
  result, so a trial never reads it.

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
from dyngrasp.pipeline.clock import CLOCK_MODES, DEFAULT_CLOCK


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
            raise ArgumentTypeError(f"must be a {self.type.__name__}, got {text!r}") from None
        problem = self.problem(value)
        if problem is not None:
            raise ArgumentTypeError(problem)
        return value

    def describe(self) -> str:
        """The option's help with its unit, valid values and default."""
        names = self.names()
        valid = f"{', '.join(names)}" if names is not None else self._range()
        unit = f" ({self.unit})" if self.unit else ""
        return f"{self.help}{unit}; {valid}; default {self.default}"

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
        **_POSITIVE,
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
    Option("pose_rate_hz", float, 5.0, "pose sensor frame rate", unit="Hz", **_POSITIVE),
    Option(
        "pose_noise_mm", float, 0.0, "pose position noise, std per axis", unit="mm", **_NONNEGATIVE
    ),
    Option(
        "pose_noise_deg",
        float,
        0.0,
        "pose rotation noise, std per axis",
        unit="deg",
        **_NONNEGATIVE,
    ),
    Option(
        "pose_latency_ms",
        float,
        0.0,
        "pose capture-to-controller latency",
        unit="ms",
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
        **_POSITIVE,
    ),
)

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


def departures(values: Mapping[str, Any] | None) -> set[str]:
    """The protocol options whose value in ``values`` (absent: the default) is off the
    default; options unknown to this version count as departures."""
    values = dict(values or {})
    out = {k for k in values if k not in _BY_NAME}
    return out | {
        o.name for o in OPTIONS if o.protocol and values.get(o.name, o.default) != o.default
    }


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
        "options": _options,
    },
)
