"""The simulated computation clock: how much simulated time each computation costs.

While the controller "thinks", the world keeps moving and the arm keeps executing its
previous trajectory. ``budget`` (the paper's protocol) charges fixed costs: 0.135 s per
grasp ranking, 0.01 s per IK call and 0.14 s per motion plan, and nothing for a check of
the trajectory being executed (the paper has none). ``measured`` charges the
measured wall time of each call, times ``scale``; it depends on the machine, so trials run
with it are reproducible only up to timing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from dyngrasp.errors import DyngraspError

BUDGET_S = {"rank": 0.135, "ik": 0.01, "plan": 0.14, "check": 0.0}
CLOCK_MODES = ("budget", "measured")
#: The paper's clock, the default of every trial.
DEFAULT_CLOCK = "budget"
#: When the trial loop starts the controller's next cycle: ``ready``, as soon as the last
#: cycle's charged computation time has passed (the paper's loop); ``observation``, also
#: not before a pose frame newer than the one the last cycle saw has arrived (a cycle
#: without new information replans on what the last one knew).
CYCLE_TRIGGERS = ("ready", "observation")


@dataclass
class ComputeClock:
    """Accumulates the charge (s of simulated time) of one control cycle."""

    mode: str = DEFAULT_CLOCK
    scale: float = 1.0
    charged_s: float = 0.0
    wall_s: dict[str, list[float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.mode not in CLOCK_MODES:
            raise DyngraspError(f"unknown clock {self.mode!r}: choose budget or measured")
        if not self.scale > 0:
            raise DyngraspError(f"clock scale must be > 0, got {self.scale}")

    def start_cycle(self) -> None:
        self.charged_s = 0.0

    def budget(self, kind: str, count: int = 1) -> float:
        """The budget charge of ``count`` calls of ``kind`` (rank, ik, plan, check)."""
        return BUDGET_S[kind] * count

    def charge(self, kind: str, wall_s: float, count: int = 1) -> float:
        """Charge ``count`` calls of ``kind`` that took ``wall_s`` seconds of wall time."""
        self.wall_s.setdefault(kind, []).append(wall_s)
        cost = self.budget(kind, count) if self.mode == "budget" else wall_s * self.scale
        self.charged_s += cost
        return cost
