"""The result of one trial: the contract of every result row (DESIGN.md)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from dyngrasp import __version__

#: The result fields measured on the wall clock: they differ between any two runs of the
#: same trial, and every other field is reproducible from the task line and options.
TIMING_FIELDS = frozenset(
    {
        "wall_s",
        "timing_s",
        "planner_ms_p50",
        "planner_ms_p99",
        "cycle_ms_p50",
        "cycle_ms_p99",
        "cycle_ms_max",
        "cycle_part_ms_p99",
    }
)


@dataclass(frozen=True)
class TrialResult:
    """A trial's outcome: the task's fields plus these. Times in s (``sim_time_s`` and
    ``grasp_time_s`` simulated, ``wall_s`` wall clock), planner and cycle percentiles in
    ms of wall time; ``failure_reason`` is None on success."""

    task: dict
    method: str
    success: bool
    grasp_time_s: float | None
    sim_time_s: float
    num_grasp_switches: int
    num_ik_calls: int
    num_replans: int
    failure_reason: str | None
    planner_ms_p50: float | None
    planner_ms_p99: float | None
    cycle_ms_p50: float | None
    cycle_ms_p99: float | None
    wall_s: float
    #: The longest cycle (ms of wall time); None without a computing cycle.
    cycle_ms_max: float | None = None
    #: Per part of a cycle (:data:`dyngrasp.pipeline.controller.CYCLE_PARTS`), the 99th
    #: percentile over the trial's cycles (ms); None without a computing cycle.
    cycle_part_ms_p99: dict[str, float] | None = None
    #: The arm's tracking error against the truth when the final approach was planned
    #: (:func:`dyngrasp.pipeline.trial.approach_offset`); None when it never was.
    approach_offset: dict | None = None
    #: The fraction of tracking cycles each predictor answered (e.g. ``{"lstm": 0.96,
    #: "kf": 0.04}``: the LSTM falls back on a Kalman filter while its history is short);
    #: None without a tracking cycle.
    prediction_sources: dict[str, float] | None = None
    #: Wall time (s) by part of the trial (:data:`dyngrasp.pipeline.trial.TIMING_PARTS`);
    #: None for a trial that did not run.
    timing_s: dict[str, float] | None = None
    #: The target's height at the end of the trial minus at its start (m). The original
    #: code judged a trial by this alone (success: >= 0.03 m after the lift), which
    #: counts an object left on a rising pad (z motion) as lifted; our judge does not.
    #: None for a trial that did not run.
    object_rise_m: float | None = None
    #: When (s, simulated) the target or an obstacle was first knocked over; None if
    #: never. Under ``knock_over`` "continue" a trial goes on after it.
    knocked_over_s: float | None = None
    #: The robot's first touch of the target while the gripper was open
    #: (:class:`dyngrasp.pipeline.trial.TrialLog`); None if never.
    first_touch: dict | None = None
    #: Cycles that retreated the hand from the target's way (``guard_s``).
    num_retreats: int = 0
    version: str = __version__

    @classmethod
    def failed(cls, task: dict, method: str, reason: str, wall_s: float) -> TrialResult:
        """A trial that ended without running to its verdict (crashed, over its wall
        limit): nothing measured."""
        return cls(
            task=task,
            method=method,
            success=False,
            grasp_time_s=None,
            sim_time_s=0.0,
            num_grasp_switches=0,
            num_ik_calls=0,
            num_replans=0,
            failure_reason=reason,
            planner_ms_p50=None,
            planner_ms_p99=None,
            cycle_ms_p50=None,
            cycle_ms_p99=None,
            wall_s=round(wall_s, 3),
        )

    def to_dict(self) -> dict:
        """The flat result row: the task's fields, then the result's."""
        d = asdict(self)
        task = d.pop("task")
        return {**task, **d}
