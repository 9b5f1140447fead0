"""The parameters of the dynamic grasping controller (Algorithm 1 of the paper)."""

from __future__ import annotations

from dataclasses import dataclass, fields

from dyngrasp.errors import DyngraspError
from dyngrasp.planning import PLAN_CHECKS

#: CANGRASP's tests (:attr:`ControllerConfig.cangrasp`).
CANGRASP_MODES = ("grasp", "grasp-or-joints", "pregrasp")
#: Which rankings the budget clock charges (:attr:`ControllerConfig.rank_charge`).
RANK_CHARGES = ("scored", "every")
#: PICKGRASP's costs (:attr:`ControllerConfig.pick_cost`).
PICK_COSTS = ("pregrasp", "both")
#: Final approaches (:attr:`ControllerConfig.final_approach`).
FINAL_APPROACHES = ("follow", "joint-linear")
#: How planned motions are executed (:attr:`ControllerConfig.execution`).
EXECUTIONS = ("timed", "waypoints")
#: Whose waypoints ``waypoints`` execution plays (:attr:`ControllerConfig.waypoint_planner`).
WAYPOINT_PLANNERS = ("ompl", "chomp", "original")
#: What PICKGRASP checks the open hand at the grasp against (:attr:`ControllerConfig.grasp_check`).
GRASP_CHECKS = ("shape", "stand-in", "none")
#: Where the planning scene puts the pad (:attr:`ControllerConfig.scene_pad`).
SCENE_PADS = ("object", "original")


@dataclass(frozen=True)
class ControllerConfig:
    """Parameters of Algorithm 1 (times in s, distances in m, angles in degrees)."""

    horizon_far_s: float = 2.0
    horizon_mid_s: float = 1.0
    horizon_near_s: float = 0.0
    far_m: float = 0.3
    near_m: float = 0.1
    approach_horizon_s: float = 1.0
    close_follow_s: float = 0.1
    cangrasp_backoff_factor: float = 1.1
    cangrasp_angle_deg: float = 20.0
    lift_m: float = 0.07
    lift_s: float = 1.0
    hold_s: float = 2.0
    waypoint_dt_s: float = 0.05
    #: Fraction of the final approach spent aligning with the pre-grasp before advancing.
    align_fraction: float = 0.5
    #: Largest joint step (rad) allowed between consecutive Cartesian waypoints' IK.
    max_waypoint_jump_rad: float = 0.5
    #: Penetration (m) tolerated between the open gripper and the target at the grasp.
    grasp_margin_m: float = 0.003
    #: What the open hand at a grasp is checked against: "shape", within
    #: ``grasp_margin_m`` of the target's own shape (the model its grasps were sampled
    #: against) and free of everything else, the target ignored; "stand-in", the same
    #: with the target as the planning scene models it (boxes and cylinders containing
    #: it, which refuse grasps whose palm reaches between the two); "none", not checked
    #: (the original solved the grasp IK without collision checking).
    grasp_check: str = "shape"
    #: Where the planning scene puts the pad: "object", under the estimated or predicted
    #: object; "original", the original code's: at its rest height on the floor while a
    #: Kalman filter predicts (the pad under the object laterally only, however high the
    #: z motion has raised it), under the object otherwise.
    scene_pad: str = "object"
    #: Seed each plan with the previous cycle's path (off: the "No Traj. Seeding" ablation).
    seeding: bool = True
    #: Wall-time cap (s) of one motion plan under the budget clock: a safety net only; the
    #: planner's iteration and check caps bind first, so results do not depend on the
    #: machine's speed.
    plan_time_s: float = 5.0
    #: Wall-time cap (s) of one motion plan under the measured clock, where a cycle costs
    #: its wall time as on a robot: a plan that runs out ends ``plan_unfinished`` and the
    #: arm goes on with its previous trajectory. From the plan's start on, its retiming
    #: checks blends only until then, and the guard's search for a retreat gets as long.
    measured_plan_s: float = 0.015
    #: The planner's budget per cycle: configurations one plan checks at most, a
    #: deterministic bound on its time (0: no cap). Where it runs out, the cycle's status is
    #: ``plan_unfinished`` and the arm goes on with its previous trajectory.
    plan_checks: int = PLAN_CHECKS
    #: The original code's lazy replanning: a cycle plans no motion while the hand is
    #: farther than this (m) from the chosen pre-grasp, the grasp is the previous cycle's,
    #: the arm is still moving along its trajectory and the object's estimate has moved
    #: less than ``lazy_travel_m`` (m) since the last plan (0: every cycle plans, as the
    #: paper's Algorithm 1 does).
    lazy_plan_m: float = 0.0
    lazy_travel_m: float = 0.1
    #: Prediction horizon of a tracking cycle: "steps", the paper's 2/1/0 s rule by the
    #: distance to the pre-grasp; or "intercept", the time the arm needs to get there.
    horizon: str = "steps"
    #: Extrapolate the pose estimate to the present (the latest observation is
    #: ``latency`` old) for the horizon and CANGRASP; off: the paper's latest observation.
    #: "intercept": aim where the object will be this long (s) after the arm arrives, so
    #: the object moves into the open hand rather than the hand onto the object.
    intercept_lead_s: float = 0.5
    estimate_now: bool = False
    #: Also check, for this long (s) after a tracking motion arrives, the arm resting at
    #: the pre-grasp against the target moving on (0: the motion's own duration only).
    hold_check_s: float = 0.0
    #: When a cycle finds no new trajectory, check the one the arm goes on executing, and
    #: the arm resting at its end for this long (s), against the target moving on; where
    #: they would meet it, retreat the hand (status ``retreating``; 0: off, the paper).
    guard_s: float = 0.0
    #: Distance (m) the open hand and arm must keep from the moving target in the checks
    #: of timed motions and rests (the final approach, which touches it, excepted);
    #: 0: contact-free only, the paper.
    target_clearance_m: float = 0.0
    #: Lift by ``lift_m`` plus the conveyor's estimated rise over the lift and the hold
    #: (off: ``lift_m`` in the world, which a rising conveyor eats into).
    lift_over_rise: bool = False
    #: When no filtered grasp is feasible, try up to this many further batches of
    #: ``FILTER_SIZE`` grasps down the ranking (0: the paper, the filtered grasps only).
    more_grasps: int = 0
    #: Of those further batches, try at most this many per cycle (0: all of them), the
    #: next cycle going on down the ranking where this one stopped (its first batch, the
    #: top ``FILTER_SIZE``, is tried in every cycle).
    more_grasps_per_cycle: int = 0
    #: CANGRASP: "grasp", the paper's test (Sec. IV-A): the end effector within
    #: ``cangrasp_backoff_factor`` b of the planned *grasp* position and within
    #: ``cangrasp_angle_deg`` of its orientation, which with the hand at the pre-grasp
    #: leaves about 0.46 b of lateral slack; "grasp-or-joints", that or, as the original
    #: code also accepted, every arm joint within the robot's
    #: ``original.cangrasp_joint_tol_rad`` of the planned pre-grasp IK; "pregrasp", the end
    #: effector within ``cangrasp_backoff_factor`` b and the angle of the pre-grasp.
    cangrasp: str = "grasp"
    #: Which rankings the budget clock charges: "scored", those that compute scores (a
    #: random draw costs nothing); "every", every ranking (the original charged 0.135 s to
    #: the random baseline too).
    rank_charge: str = "scored"
    #: PICKGRASP's cost: "pregrasp", the joint distance from the arm to the pre-grasp IK;
    #: "both", that plus the distance from the arm to the grasp IK (the original).
    pick_cost: str = "pregrasp"
    #: The final approach: "follow", a Cartesian path planned in the object's predicted
    #: frame (align, advance, close while following, lift); "joint-linear", the
    #: original's: from the arm's configuration, joint-linear over ``approach_horizon_s``
    #: to the grasp IK at the pose predicted that far ahead, close while holding still,
    #: lift.
    final_approach: str = "follow"
    #: How planned tracking motions are executed: "timed", retimed time-optimally from
    #: the arm's velocity; "waypoints", as the original played its planner's waypoints
    #: (OMPL's interpolation, MoveIt's time parameterisation, one target per physics step
    #: with each segment a step short: :mod:`dyngrasp.planning.waypoint_execution`), and
    #: the joint-linear approach's first target, the pre-grasp IK, commanded at once.
    execution: str = "timed"
    #: Under ``waypoints`` execution, the planner whose waypoints are played: "ompl", the
    #: path's vertices interpolated as OMPL did; "chomp", CHOMP's fixed number of states
    #: per plan; "original", the one the robot's original Table I ran
    #: (:attr:`~dyngrasp.robots.spec.OriginalExecution.planner`: OMPL for the UR5, CHOMP
    #: for the Mico).
    waypoint_planner: str = WAYPOINT_PLANNERS[0]


_CHOICES = {
    "cangrasp": CANGRASP_MODES,
    "rank_charge": RANK_CHARGES,
    "pick_cost": PICK_COSTS,
    "final_approach": FINAL_APPROACHES,
    "execution": EXECUTIONS,
    "waypoint_planner": WAYPOINT_PLANNERS,
    "grasp_check": GRASP_CHECKS,
    "scene_pad": SCENE_PADS,
}


def check_overrides(overrides: dict[str, object]) -> None:
    """DyngraspError unless every key of ``overrides`` is a :class:`ControllerConfig`
    field, its value has the field's type and, for a named mode, is one of its names."""
    known = {f.name: f for f in fields(ControllerConfig)}
    defaults = ControllerConfig()
    for name, value in overrides.items():
        if name not in known:
            raise DyngraspError(
                f"unknown controller parameter {name!r}: choose one of {', '.join(known)}"
            )
        default = getattr(defaults, name)
        if type(value) is not type(default) and not (
            isinstance(default, float) and type(value) is int
        ):
            raise DyngraspError(
                f"controller parameter {name} takes a {type(default).__name__}, got {value!r}"
            )
        if name in _CHOICES and value not in _CHOICES[name]:
            raise DyngraspError(
                f"controller parameter {name}: unknown value {value!r}: choose one of "
                f"{', '.join(_CHOICES[name])}"
            )
