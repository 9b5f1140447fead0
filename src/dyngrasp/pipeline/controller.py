"""The dynamic grasping controller of Algorithm 1 (the paper, Sec. IV-A).

The controller sees observations and returns commands; it never touches the physics
simulator, so a real robot driver can drive it the same way. Two entry points:

* :meth:`DynamicGraspController.observe` takes a timestamped pose of the target (5 Hz in
  the paper's protocol) and updates the motion predictor;
* :meth:`DynamicGraspController.cycle` runs one iteration of the loop on the latest arm
  state and returns a :class:`Command`: a trajectory (absolute times) that replaces the
  one being executed once the cycle's charged computation time has passed, and when to
  close the hand, and, for a cycle that computed, a :class:`CycleTrace` of what it saw
  and decided (for recording and display; the controller never reads it back).

One tracking cycle: predict the object pose ``t`` ahead (t = 2/1/0 s as the end effector
is more than 0.3 m / 0.1-0.3 m / under 0.1 m from the planned pre-grasp), convert the
grasps to it, filter, pick the grasp whose pre-grasp and grasp IK are closest in joint
space to the current configuration, and move toward its pre-grasp. When CANGRASP holds
(end effector within 1.1 b and 20 degrees of the pre-grasp at the *estimated* object
pose), the final approach is planned open loop: predict ``t' = 1 s`` ahead, move to the
grasp to arrive then, close the hand while moving with the target, lift and hold.

The hand needs time to close: the controller keeps moving with the target for
``max(t'', closing time)``, the closing time estimated from the grasp's width and the
finger speed (the paper's t'' = 0.1 s is shorter than any real parallel gripper closes).
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import (
    Pose,
    angle_between_rotations,
    invert_transform,
    make_transform,
    matrix_to_quat,
    quat_slerp,
    quat_to_matrix,
)
from dyngrasp.grasps import GraspSet
from dyngrasp.physical import PAD_HALF_HEIGHT_M
from dyngrasp.pipeline.clock import ComputeClock
from dyngrasp.pipeline.config import ControllerConfig
from dyngrasp.pipeline.rankers import FILTER_SIZE, AllGrasps, GraspRanker
from dyngrasp.planning.collision import EDGE_STEP_RAD, CollisionChecker
from dyngrasp.planning.path_retime import retime_path
from dyngrasp.planning.planner import SeededPlanner
from dyngrasp.planning.trajectory import EXECUTION_DT, JointTrajectory
from dyngrasp.planning.waypoint_execution import (
    chomp_states,
    iptp_durations,
    ompl_states,
    stepped,
)
from dyngrasp.prediction import Predictor
from dyngrasp.robots import (
    RobotSpec,
    fk,
    nearest_equivalent,
    nearest_solution,
    solve_ik,
    solve_ik_path,
)

#: The original code's closing time (s) in its final approach: the hand closes over
#: 0.2 s while following the object (the paper's t'' = 0.1 s).
JOINT_LINEAR_CLOSE_S = 0.2

#: The horizons (s after the cycle's time) of a :class:`CycleTrace`'s predicted path: the
#: far horizon of the 2/1/0 s rule, every 0.1 s.
TRACE_PATH_S = np.linspace(0.0, 2.0, 21)

IK_RETRY_S = 1.0
#: The guard's Cartesian retreats (:meth:`DynamicGraspController._guard`), tried in
#: order: (m up in the world, m back along the hand's approach axis, m horizontally
#: toward the robot's base) from where the hand is.
RETREATS_M = (
    (0.1, 0.0, 0.0),
    (0.1, 0.05, 0.0),
    (0.0, 0.08, 0.0),
    (0.0, 0.0, 0.1),
    (0.08, 0.0, 0.08),
    (0.2, 0.0, 0.0),
    (0.1, 0.12, 0.0),
)
#: Cartesian waypoints of a retreat.
RETREAT_WAYPOINTS = 6
"""A target that random IK seeds did not solve gets random seeds again after this long (s);
meanwhile only its warm start and the arm's configuration seed it (numerical IK)."""


@dataclass(frozen=True)
class ArmState:
    """The arm as measured at time ``t`` (s): joints (rad) and joint velocities (rad/s)."""

    t: float
    q: np.ndarray
    qd: np.ndarray


class Status(StrEnum):
    """What a cycle found (ruckig's ``Result`` in spirit): every :class:`Command` says."""

    #: No pose observed yet: nothing to predict from.
    WAITING = "waiting"
    #: A new trajectory toward the chosen grasp's pre-grasp.
    TRACKING = "tracking"
    #: None of the ranked grasps has a collision-free IK at its pre-grasp and grasp.
    NO_REACHABLE_GRASP = "no_reachable_grasp"
    #: A grasp was reachable but the planner found no path to its pre-grasp: the arm where
    #: it will be when the plan takes effect is not free, or a found path failed its
    #: validation.
    PLAN_FAILED = "plan_failed"
    #: A grasp was reachable but the planner's budget (``plan_checks``, or its iteration
    #: cap) ran out before it found a path: the arm goes on with its previous trajectory.
    PLAN_UNFINISHED = "plan_unfinished"
    #: Lazy replanning (``lazy_plan_m``): the hand far from the pre-grasp of the same
    #: grasp and the object barely moved since the last plan: no new motion is planned and
    #: the arm goes on with its trajectory.
    KEEPING = "keeping"
    #: A path was found, but its timed trajectory meets the moving target (or, with
    #: ``hold_check_s``, the arm resting at the pre-grasp would).
    PATH_BLOCKED = "path_blocked"
    #: CANGRASP held: the final approach (approach, close, lift, hold) is the trajectory.
    APPROACHING = "approaching"
    #: The final approach is committed: nothing is left to decide.
    DONE = "done"
    #: No new trajectory, and the previous one (or the arm resting at its end) would meet
    #: the moving target: a short retreat of the hand (``guard_s``).
    RETREATING = "retreating"

    @property
    def found_grasp(self) -> bool:
        """Did this tracking cycle find a reachable grasp?"""
        return self in (
            Status.TRACKING,
            Status.KEEPING,
            Status.PLAN_FAILED,
            Status.PLAN_UNFINISHED,
            Status.PATH_BLOCKED,
        )


@dataclass
class CycleTrace:
    """What one computing cycle saw and decided: the record a viewer shows. Poses are in
    the world (robot base) frame, xyzw quaternions; times in s of simulated time.

    ``t``: the cycle's time. ``estimate``: the object pose (7,) the predictor gives for
    its latest observation. ``predicted_path``: the predicted object poses (H, 7) at
    ``t + TRACE_PATH_S``. ``can_grasp``: whether CANGRASP held; ``cangrasp_m`` /
    ``cangrasp_deg``: the TCP's distance (m) and angle (degrees) to the chosen grasp's
    CANGRASP frame (None before a grasp is chosen). ``predicted``: the object pose (7,)
    the tracking aimed at, predicted for ``predicted_t``. ``ranked``: the grasp indices
    the ranker gave (best first), ``ranked_tcp`` their TCP poses (R, 7) at ``predicted``;
    ``scores``: per score name (:attr:`~dyngrasp.pipeline.rankers.ScoredRanker.score_name`)
    the score (R,) of each. ``chosen``: the grasp PICKGRASP chose (None: none
    reachable), with its ``grasp`` and ``pregrasp`` TCP poses (4, 4) at ``predicted`` and
    the pre-grasp's IK ``q_pre`` (rad); in a cycle that starts the final approach, the
    grasp it closes on, at the pose predicted for the closing, and the pre-grasp at the
    estimated present pose. ``cycle_ms`` and ``parts_ms``: the cycle's wall time (ms), in
    all and per :data:`CYCLE_PARTS`."""

    t: float
    estimate: np.ndarray
    predicted_path: np.ndarray | None = None
    can_grasp: bool = False
    cangrasp_m: float | None = None
    cangrasp_deg: float | None = None
    predicted: np.ndarray | None = None
    predicted_t: float | None = None
    ranked: np.ndarray | None = None
    ranked_tcp: np.ndarray | None = None
    scores: dict[str, np.ndarray] = field(default_factory=dict)
    chosen: int | None = None
    grasp: np.ndarray | None = None
    pregrasp: np.ndarray | None = None
    q_pre: np.ndarray | None = None
    cycle_ms: float = 0.0
    parts_ms: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Command:
    """What a cycle decided, and why (``status``). ``trajectory`` (absolute times; None:
    keep the current one) replaces the current one ``compute_s`` seconds after the
    observation; ``close_at`` (s) is when to close the hand; ``done_at`` (s) is when the
    grasp attempt is over and success can be judged. ``trace``: what a computing cycle
    saw and decided (None for WAITING and DONE)."""

    compute_s: float
    status: Status
    trajectory: JointTrajectory | None = None
    close_at: float | None = None
    done_at: float | None = None
    trace: CycleTrace | None = None


#: The parts of a cycle's wall time (:attr:`ControllerStats.cycle_parts_ms`): CANGRASP
#: and the prediction; the grasp ranking; the IK of the ranked grasps; the rest of
#: PICKGRASP (its collision checks); the path search with its shortcutting; the
#: retiming; the timed trajectory's collision check against the moving target; and the
#: final approach's planning (its IK and check).
CYCLE_PARTS = ("predict", "rank", "ik", "pick", "plan", "retime", "check", "approach")


@dataclass
class ControllerStats:
    num_ik_calls: int = 0
    num_replans: int = 0
    num_grasp_switches: int = 0
    num_cycles: int = 0
    #: Cycles that computed, per status (:class:`Status` value -> count); WAITING and
    #: DONE cycles compute nothing and are not counted (nor in ``num_cycles``).
    statuses: dict[str, int] = field(default_factory=dict)
    grasp_time_s: float | None = None
    cycle_ms: list[float] = field(default_factory=list)
    plan_ms: list[float] = field(default_factory=list)
    #: Per computing cycle, the wall time (ms) of each of :data:`CYCLE_PARTS`.
    cycle_parts_ms: list[dict[str, float]] = field(default_factory=list)
    #: Tracking cycles per predictor that answered their prediction
    #: (:meth:`~dyngrasp.prediction.base.Predictor.source`).
    prediction_sources: dict[str, int] = field(default_factory=dict)


def joint_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean joint-space distance (rad) between configurations (broadcasting)."""
    return np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1)


class DynamicGraspController:
    """Algorithm 1 for one target object.

    ``grasps`` are in the object frame; ``ranker`` (FilterGrasps; default every grasp)
    picks the grasps to try each cycle at the predicted pose and the *estimated*
    velocity; ``scene`` answers the collision checks, with the target and pad placed
    where the predictor expects them.
    """

    def __init__(
        self,
        robot: RobotSpec,
        grasps: GraspSet,
        predictor: Predictor,
        scene: CollisionChecker,
        object_name: str,
        object_bottom_z: float,
        config: ControllerConfig | None = None,
        clock: ComputeClock | None = None,
        ranker: GraspRanker | None = None,
        seed: int = 0,
    ) -> None:
        self.robot = robot
        self.grasps = grasps
        self.predictor = predictor
        self.scene = scene
        self.object_name = object_name
        self.object_bottom_z = object_bottom_z
        self.cfg = config or ControllerConfig()
        self.clock = clock or ComputeClock()
        self._pad_at_rest = self.cfg.scene_pad == "original" and predictor.source_name == "kf"
        """Does the planning scene keep the pad at its rest height (:meth:`_pads`)?"""
        self.ranker = ranker or AllGrasps()
        self.rng = np.random.default_rng(seed)
        self._ik_warm: dict[tuple[int, bool], np.ndarray] = {}
        """The last IK solution of each (grasp index, is-grasp-not-pre-grasp) target, nearest
        the arm then: next cycle's warm start for the same target (numerical IK)."""
        self._ik_failed_at: dict[tuple[int, bool], float] = {}
        """When (s) random IK seeds last failed on a target; retried after ``IK_RETRY_S``."""
        self.stats = ControllerStats()
        self._trace = CycleTrace(0.0, np.full(7, np.nan))
        """The trace the running cycle fills in (:class:`CycleTrace`)."""
        self.phase = "track"
        self.current: int | None = None
        self.planned_pregrasp: np.ndarray | None = None
        """The chosen grasp's pre-grasp pose (world) at the pose it was chosen for."""
        self.planned_q_pre: np.ndarray | None = None
        """The pre-grasp IK the latest tracking cycle planned to."""
        self.trajectory = JointTrajectory.hold(robot.home)
        self.previous_path: np.ndarray | None = None
        self.arrival_s: float | None = None
        """When (s) the latest tracking trajectory reaches its pre-grasp ("intercept")."""
        self.aim_s: float | None = None
        """The time (s) the latest "intercept" cycle aimed at (:meth:`_intercept_s`)."""
        self._next_batch = 1
        """The ranking's batch the next capped search goes on from (``more_grasps``)."""
        self._planned_from: np.ndarray | None = None
        """The object's estimated position (m, world) when the last motion plan was made."""
        self.planner = SeededPlanner(
            scene,
            robot,
            rng=self.rng,
            seeding=self.cfg.seeding,
            max_time_s=self._plan_wall_cap_s(),
            max_checks=self.cfg.plan_checks,
        )
        # Compile (or load from numba's cache) the numerical IK and, for waypoints
        # execution, MoveIt's timing now, before the first observation, not inside a
        # cycle; the IK with its own generator, so the trial's is untouched.
        home = fk(robot, robot.home)[None]
        solve_ik(robot, home, seeds=robot.home[None], n_random_seeds=0)
        solve_ik_path(robot, home, robot.home, self.cfg.max_waypoint_jump_rad)
        nearest_solution(robot, robot.home[None], robot.home)
        if self.cfg.execution == "waypoints":
            states = np.stack([robot.home, robot.home + 0.1])
            iptp_durations(states, robot.max_velocity, robot.max_acceleration, np.zeros(robot.dof))

    def _plan_wall_cap_s(self) -> float:
        """The planner's wall-time cap (s): :attr:`ControllerConfig.plan_time_s` under the
        budget clock, also at most :attr:`ControllerConfig.measured_plan_s` under the
        measured one."""
        if self.clock.mode == "measured":
            return min(self.cfg.plan_time_s, self.cfg.measured_plan_s)
        return self.cfg.plan_time_s

    # ------------------------------------------------------------------ perception
    def observe(self, t: float, pose: Pose | None) -> None:
        """A measured target pose at time ``t`` (None: not detected this frame)."""
        if pose is not None:
            self.predictor.update(t, pose)

    def pose_at(self, t: float) -> Pose:
        """The predicted object pose at absolute time ``t``."""
        return self.predictor.predict(max(0.0, t - self.predictor.last_time))

    def _predicted_rows(self, times: np.ndarray) -> np.ndarray:
        """The predicted object poses at absolute times ``times`` (s), rows (N, 7)
        ``[x, y, z, qx, qy, qz, qw]``, in one prediction."""
        horizons = np.maximum(0.0, np.asarray(times, float) - self.predictor.last_time)
        return self.predictor.predict_many(horizons)

    def object_matrices_at(self, times: np.ndarray) -> np.ndarray:
        """The predicted object poses at absolute times ``times`` (s) as transforms
        (N, 4, 4), in one prediction."""
        rows = self._predicted_rows(times)
        return make_transform(quat_to_matrix(rows[:, 3:]), rows[:, :3])

    # ------------------------------------------------------------------ the loop
    def cycle(self, arm: ArmState) -> Command:
        """One iteration of Algorithm 1 at time ``arm.t``.

        A new trajectory starts where the cycle expects it to take effect: ``arm.t`` plus
        the charged computation, a motion plan at its budget. Under the measured clock the
        command can take effect sooner (the cycle's own wall time); its trajectory then
        carries the previous one on from ``arm.t`` to its start
        (:meth:`~dyngrasp.planning.trajectory.JointTrajectory.joined`), so that the arm's
        commands stay continuous.

        The cycle runs with Python's automatic garbage collection paused, as a real-time
        loop runs: a collection (up to 12 ms measured inside cycles) happens in the
        caller's time between cycles, at its next allocation."""
        collecting = gc.isenabled()
        gc.disable()
        try:
            return self._cycle(arm)
        finally:
            if collecting:
                gc.enable()

    def _cycle(self, arm: ArmState) -> Command:
        """:meth:`cycle`'s work."""
        if self.phase != "track":
            return Command(compute_s=0.0, status=Status.DONE)
        if not self.predictor.ready:
            return Command(compute_s=0.0, status=Status.WAITING)
        wall0 = time.perf_counter()
        self._parts = dict.fromkeys(CYCLE_PARTS, 0.0)
        self._trace = CycleTrace(arm.t, np.asarray(self.predictor.predict_many([0.0])[0]))
        self.clock.start_cycle()
        self.stats.num_cycles += 1
        can_grasp = self._can_grasp(arm)
        self._lap("predict", wall0)
        previous = self.trajectory
        cmd = self._plan_final_approach(arm) if can_grasp else None
        if cmd is None:
            cmd = self._track(arm)
        if cmd.trajectory is not None and self.clock.mode == "measured":
            joined = previous.joined(cmd.trajectory, arm.t)
            if self.trajectory is cmd.trajectory:
                self.trajectory = joined
            cmd = replace(cmd, trajectory=joined)
        self.stats.cycle_ms.append(1e3 * (time.perf_counter() - wall0))
        self.stats.cycle_parts_ms.append({k: 1e3 * v for k, v in self._parts.items()})
        key = cmd.status.value
        self.stats.statuses[key] = self.stats.statuses.get(key, 0) + 1
        trace = self._trace
        trace.can_grasp = can_grasp
        trace.cycle_ms = self.stats.cycle_ms[-1]
        trace.parts_ms = self.stats.cycle_parts_ms[-1]
        horizons = np.maximum(0.0, arm.t + TRACE_PATH_S - self.predictor.last_time)
        trace.predicted_path = np.asarray(self.predictor.predict_many(horizons))
        return replace(cmd, trace=trace)

    def _intercept_s(self, arm: ArmState) -> float:
        """The time (s) whose predicted pose an "intercept" cycle aims at: the latest
        motion's arrival plus ``intercept_lead_s`` (one step of the fixed-point iteration
        t = T_arm(pose(t))); kept while it is still ahead and the hand is within
        ``near_m`` of its pre-grasp, so that the object moves into the waiting hand
        however often the cycles come."""
        aim = self.aim_s
        if aim is None or aim <= arm.t or self._pregrasp_m(arm) > self.cfg.near_m:
            aim = max(arm.t, self.arrival_s) + self.cfg.intercept_lead_s
        self.aim_s = aim
        return aim

    def _lap(self, part: str, since: float) -> float:
        """Add the wall time since ``since`` (``time.perf_counter`` s) to this cycle's
        ``part``; returns now."""
        now = time.perf_counter()
        self._parts[part] += now - since
        return now

    def _pregrasp_m(self, arm: ArmState) -> float:
        """The TCP's distance (m) to the chosen grasp's planned pre-grasp (inf before one
        is chosen)."""
        if self.planned_pregrasp is None:
            return float("inf")
        ee = fk(self.robot, arm.q)
        return float(np.linalg.norm(ee[:3, 3] - self.planned_pregrasp[:3, 3]))

    def _horizon(self, arm: ArmState) -> float:
        d = self._pregrasp_m(arm)
        if d > self.cfg.far_m:
            return self.cfg.horizon_far_s
        if d > self.cfg.near_m:
            return self.cfg.horizon_mid_s
        return self.cfg.horizon_near_s

    def _place_scene(self, pose: Pose) -> None:
        """Put the target and the pad of the planning scene at the object pose ``pose``."""
        self.scene.set_target(self.object_name, pose)
        self.scene.set_pad(self._pads(pose.position)[0])

    def _pads(self, positions: np.ndarray) -> np.ndarray:
        """The pad centres (N, 3) (m) under the object at ``positions`` (N, 3) m; at the
        pad's rest height (its centre ``PAD_HALF_HEIGHT_M`` above the floor) where
        :attr:`ControllerConfig.scene_pad` is "original" and a Kalman filter predicts."""
        pads = np.array(positions, float).reshape(-1, 3)
        if self._pad_at_rest:
            pads[:, 2] = PAD_HALF_HEIGHT_M
        else:
            pads[:, 2] += self.object_bottom_z - PAD_HALF_HEIGHT_M
        return pads

    def _free_moving(self, q: np.ndarray, times: np.ndarray, ignore_target: bool = False):
        """Collision-free flags of configurations ``q`` (N, dof), configuration k with the
        target and pad where they are predicted at ``times[k]`` (absolute, s)."""
        rows = self._predicted_rows(times)
        return self.scene.free_moving(
            q,
            self.object_name,
            rows,
            self._pads(rows[:, :3]),
            ignore_target=ignore_target,
            clearance_m=self.cfg.target_clearance_m,
        )

    def _track(self, arm: ArmState) -> Command:
        t_predict = time.perf_counter()
        if self.cfg.horizon == "intercept" and self.arrival_s is not None:
            t_goal = self._intercept_s(arm)
        elif self.cfg.estimate_now:
            t_goal = arm.t + self._horizon(arm)
        else:
            t_goal = None
        if t_goal is None:  # the paper: the horizon counts from the latest observation
            horizon = self._horizon(arm)
            predicted = self.predictor.predict(horizon)
            t_goal = self.predictor.last_time + horizon
        else:
            predicted = self.pose_at(t_goal)
        self._trace.predicted = np.array(predicted.to_list())
        self._trace.predicted_t = t_goal
        source = self.predictor.source()
        self.stats.prediction_sources[source] = self.stats.prediction_sources.get(source, 0) + 1
        self._lap("predict", t_predict)
        status, traj = self._track_to(arm, predicted)
        if traj is None and self.cfg.guard_s > 0:
            traj = self._guard(arm)
            if traj is not None:
                self.trajectory = traj
                return Command(
                    compute_s=self.clock.charged_s, status=Status.RETREATING, trajectory=traj
                )
        if traj is None:
            return Command(compute_s=self.clock.charged_s, status=status)
        if self.cfg.horizon == "intercept":
            # t = T_arm(pose(t)) by fixed-point iteration, one step per cycle: the next
            # cycle aims where the object will be when this motion arrives
            self.arrival_s = traj.end_time
        self.trajectory = traj
        self.stats.num_replans += 1
        return Command(compute_s=self.clock.charged_s, status=status, trajectory=traj)

    def _track_to(self, arm: ArmState, predicted: Pose) -> tuple[Status, JointTrajectory | None]:
        """Pick a grasp at the object's ``predicted`` pose and plan toward its pre-grasp;
        returns (the cycle's status, the trajectory or None).

        The ranker's ``FILTER_SIZE`` grasps are tried; with ``more_grasps`` = k, the
        ranking is ``FILTER_SIZE * (k + 1)`` long and tried a batch of ``FILTER_SIZE`` at
        a time until one has a reachable grasp: the first batch, then at most
        ``more_grasps_per_cycle`` further ones (all k where 0), from where the previous
        cycle's search stopped."""
        obj = predicted.matrix()
        t_rank = time.perf_counter()
        velocity = self.predictor.velocity()
        extra = self.cfg.more_grasps
        size = FILTER_SIZE * (1 + extra)
        ranking = self.ranker.ranked(self.grasps, predicted, velocity, self.rng, size)
        ranked = np.asarray(ranking.indices)
        self._lap("rank", t_rank)
        tcp = obj @ self.grasps.grasps[ranked]
        self._trace.ranked, self._trace.scores = ranked, ranking.scores
        self._trace.ranked_tcp = np.concatenate([tcp[:, :3, 3], matrix_to_quat(tcp)], axis=1)
        if self.ranker.charged or self.cfg.rank_charge == "every":
            self.clock.charge("rank", time.perf_counter() - t_rank)
        choice = None
        for batch in self._batches(len(ranked)):
            idx = ranked[batch * FILTER_SIZE : (batch + 1) * FILTER_SIZE] if extra else ranked
            choice = self._pick_grasp(arm, obj, idx, predicted)
            if choice is not None:
                self._next_batch = 1
                break
        if choice is None:
            return Status.NO_REACHABLE_GRASP, None
        g, q_pre, _ = choice
        switched = self.current is not None and g != self.current
        if switched:
            self.stats.num_grasp_switches += 1
        self.current = g
        self.planned_pregrasp = obj @ self.grasps.pregrasps[g]
        self.planned_q_pre = q_pre
        trace = self._trace
        trace.chosen, trace.pregrasp, trace.q_pre = g, self.planned_pregrasp, q_pre
        trace.grasp = obj @ self.grasps.grasps[g]
        if self._lazy(arm, switched):
            return Status.KEEPING, None
        return self._plan_to(arm, q_pre)

    def _lazy(self, arm: ArmState, switched: bool) -> bool:
        """Does lazy replanning (:attr:`ControllerConfig.lazy_plan_m`) skip this cycle's
        motion plan? The original's test: the hand (TCP, world) farther than
        ``lazy_plan_m`` from the chosen pre-grasp, the grasp not ``switched``, the arm's
        trajectory not yet ended, and the object's estimate less than ``lazy_travel_m``
        from where it was at the last plan."""
        cfg = self.cfg
        if cfg.lazy_plan_m <= 0 or switched or self._planned_from is None:
            return False
        if arm.t >= self.trajectory.end_time:
            return False
        ee = fk(self.robot, arm.q)[:3, 3]
        if np.linalg.norm(ee - self.planned_pregrasp[:3, 3]) <= cfg.lazy_plan_m:
            return False
        return bool(
            np.linalg.norm(self._trace.estimate[:3] - self._planned_from) < cfg.lazy_travel_m
        )

    def _batches(self, n_ranked: int) -> list[int]:
        """The ranking's batches (of ``FILTER_SIZE``) this cycle tries, in order: the
        first, then the further ones from where the last unsuccessful search stopped,
        at most ``more_grasps_per_cycle`` of them (every one where 0)."""
        extra = self.cfg.more_grasps
        if not extra:
            return [0]
        n = max(1, -(-n_ranked // FILTER_SIZE))
        cap = self.cfg.more_grasps_per_cycle
        if cap <= 0 or cap >= n - 1:
            return list(range(n))
        start = self._next_batch if 1 <= self._next_batch < n else 1
        deeper = [1 + (start - 1 + k) % (n - 1) for k in range(cap)]
        self._next_batch = 1 + (deeper[-1] % (n - 1))
        return [0, *deeper]

    def _pick_grasp(self, arm: ArmState, obj: np.ndarray, idx: np.ndarray, pose: Pose):
        """PICKGRASP: (grasp index, pre-grasp IK, grasp IK) closest to the arm, or None.

        The cost is the joint distance from the arm to the pre-grasp IK (``pick_cost``
        "pregrasp"), plus the distance from the arm to the grasp IK ("both"). A grasp
        counts only where its pre-grasp IK is collision-free, its grasp IK follows from
        the pre-grasp without a large joint jump, and the open gripper at the grasp
        passes ``grasp_check``: free as the final approach checks it (the target ignored)
        and within ``grasp_margin_m`` of the target's shape ("shape") or stand-in
        ("stand-in"), or unchecked ("none")."""
        if len(idx) == 0:
            return None
        q_now, t_now, n = arm.q, arm.t, len(idx)
        pre_w = obj @ self.grasps.pregrasps[idx]
        grasp_w = obj @ self.grasps.grasps[idx]
        t_ik = time.perf_counter()
        targets = np.concatenate([pre_w, grasp_w])
        keys = [(int(g), j >= n) for j, g in enumerate(np.concatenate([idx, idx]))]
        warm = np.array([self._ik_warm.get(k, np.full(self.robot.dof, np.nan)) for k in keys])
        retry = np.array([t_now - self._ik_failed_at.get(k, -np.inf) >= IK_RETRY_S for k in keys])
        sols = solve_ik(
            self.robot,
            targets,
            seeds=q_now[None],
            rng=self.rng,
            random_if_unsolved=True,
            target_seeds=warm,
            random_allowed=retry,
        )
        for k, sol, tried in zip(keys, sols, retry, strict=True):
            if len(sol):
                self._ik_warm[k] = sol[0]
                self._ik_failed_at.pop(k, None)
            elif tried:
                self._ik_failed_at[k] = t_now
        self.stats.num_ik_calls += len(targets)
        self.clock.charge("ik", time.perf_counter() - t_ik, count=len(targets))
        t_pick = self._lap("ik", t_ik)
        self._place_scene(pose)
        both = self.cfg.pick_cost == "both"
        # every grasp's pre-grasp solutions, nearest the arm first, shifted in one batch;
        # the cheap collision test runs on all of them, the exact check only on those the
        # search reaches
        solved = [k for k in range(n) if len(sols[k]) and len(sols[n + k])]
        cands = []
        if solved:
            pre_all = nearest_equivalent(
                self.robot, np.concatenate([sols[k] for k in solved]), q_now
            )
            dist_all = joint_distance(pre_all, q_now)
            start = 0
            for k in solved:
                end = start + len(sols[k])
                order = np.argsort(dist_all[start:end])
                cands.append(
                    (k, pre_all[start:end][order], dist_all[start:end][order], sols[n + k])
                )
                start = end
        free_pre = (
            self.scene.free_when_asked(np.concatenate([c[1] for c in cands])) if cands else []
        )
        jump = self.cfg.max_waypoint_jump_rad * 4

        def grasp_ik(grs: np.ndarray, q_pre: np.ndarray) -> np.ndarray | None:
            """The grasp IK nearest the pre-grasp IK, None when the joints jump."""
            q_g = nearest_solution(self.robot, grs, q_pre)
            return None if joint_distance(q_g, q_pre) > jump else q_g

        def grasp_free(q_g: np.ndarray) -> bool:
            check, margin = self.cfg.grasp_check, self.cfg.grasp_margin_m
            if check == "none":
                return True
            if check == "shape":
                at_target = self.scene.clear_of_target_shape(q_g, margin)
            else:
                at_target = bool(self.scene.free(q_g, margin_m=margin)[0])
            return at_target and bool(self.scene.free(q_g, ignore_target=True)[0])

        best = None
        if cands and not both:
            # the cost is the pre-grasp distance alone: the first candidate that passes, in
            # ascending cost (ties in the grasps' order), is the cheapest
            pre = np.concatenate([c[1] for c in cands])
            dist = np.concatenate([c[2] for c in cands])
            owner = np.concatenate([np.full(len(c[1]), j) for j, c in enumerate(cands)])
            for f in np.argsort(dist, kind="stable"):
                if not free_pre[f]:
                    continue
                k, grs = cands[owner[f]][0], cands[owner[f]][3]
                q_g = grasp_ik(grs, pre[f])
                if q_g is not None and grasp_free(q_g):
                    best = (float(dist[f]), int(idx[k]), pre[f], q_g)
                    break
        elif both:
            # grasp by grasp, the first pre-grasp solution (nearest first) that passes and
            # costs less, by both distances, than the best so far
            start = 0
            for k, pre, dist, grs in cands:
                first, start = start, start + len(pre)
                for i, (q_pre, d_pre) in enumerate(zip(pre, dist, strict=True)):
                    cost = float(d_pre)
                    if best is not None and cost >= best[0]:
                        break
                    if not free_pre[first + i]:
                        continue
                    q_g = grasp_ik(grs, q_pre)
                    if q_g is None:
                        continue
                    cost += float(joint_distance(q_g, q_now))
                    if best is not None and cost >= best[0]:
                        continue
                    if grasp_free(q_g):
                        best = (cost, int(idx[k]), q_pre, q_g)
                        break
        self._lap("pick", t_pick)
        return None if best is None else best[1:]

    def _plan_to(self, arm: ArmState, goal: np.ndarray) -> tuple[Status, JointTrajectory | None]:
        """Motion to ``goal`` starting where the arm will be when the plan takes effect:
        (TRACKING, the trajectory), or (PLAN_FAILED, PLAN_UNFINISHED or PATH_BLOCKED, None).

        The seeded planner finds a collision-free path in the scene (the target at its
        predicted pose), seeded by the previous cycle's path unless seeding is off; the
        path is retimed from the arm's velocity at that moment, and the timed trajectory is
        checked once more against the target where it will be along the way.
        """
        t_plan = time.perf_counter()
        t_apply = arm.t + self.clock.charged_s + self.clock.budget("plan")
        q0, v0 = self.trajectory.sample(t_apply)
        seed = self.previous_path if self.cfg.seeding else None
        result = self.planner.plan(q0, goal, seed)  # capped in wall time: _plan_wall_cap_s
        t_part = self._lap("plan", t_plan)
        traj = None
        status = Status.PLAN_UNFINISHED if result.capped else Status.PLAN_FAILED
        if result.path is not None:
            traj = self._timed(t_apply, result.path, v0, self._measured_deadline(t_plan))
            t_part = self._lap("retime", t_part)
            status = Status.TRACKING
            if not self._run_free(traj):
                traj, status = None, Status.PATH_BLOCKED
            self._lap("check", t_part)
        self.stats.plan_ms.append(1e3 * (time.perf_counter() - t_plan))
        self.clock.charge("plan", time.perf_counter() - t_plan)
        if traj is not None:
            self.previous_path = result.path
            self._planned_from = np.array(self._trace.estimate[:3])
        return status, traj

    def _measured_deadline(self, since: float) -> float | None:
        """Under the measured clock, when (``time.perf_counter()`` s) a search begun at
        ``since`` must end: :attr:`ControllerConfig.measured_plan_s` later; None under
        the budget clock."""
        if self.clock.mode != "measured":
            return None
        return since + self.cfg.measured_plan_s

    def _timed(
        self, t0: float, path: np.ndarray, v0: np.ndarray, deadline: float | None = None
    ) -> JointTrajectory:
        """The planned ``path`` as the arm will execute it from ``t0`` (s), moving at
        ``v0`` (rad/s) then (:attr:`ControllerConfig.execution`): retimed (its blends
        checked until ``deadline``, :func:`~dyngrasp.planning.path_retime.retime_path`),
        or played as the original played its planner's waypoints."""
        if self.cfg.execution == "timed":
            return retime_path(t0, path, v0, self.robot, scene=self.scene, deadline=deadline)
        original = self.robot.original
        if original is None:
            raise DyngraspError(
                f"execution waypoints needs {self.robot.name}'s original planner, which only "
                "the UR5 and the Mico have: use execution timed"
            )
        planner = self.cfg.waypoint_planner
        if planner == "original":
            planner = original.planner
        if planner == "chomp":
            states = chomp_states(path)
        else:
            states = ompl_states(path, original.plan_segment_rad)
        limits = (self.robot.max_velocity, self.robot.max_acceleration)
        return stepped(t0, states, iptp_durations(states, *limits, v0))

    def _rest_rows(
        self, traj: JointTrajectory, rest_s: float | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The configurations (N, dof) and absolute times (N,) s at which the arm resting
        at the trajectory's end for ``rest_s`` (default ``hold_check_s``) after it is
        checked: every ``waypoint_dt_s``; none when ``rest_s`` is 0."""
        rest_s = self.cfg.hold_check_s if rest_s is None else rest_s
        if rest_s <= 0:
            return np.empty((0, self.robot.dof)), np.empty(0)
        n = max(1, int(np.ceil(rest_s / self.cfg.waypoint_dt_s)))
        times = traj.end_time + np.linspace(0.0, rest_s, n + 1)[1:]
        return np.tile(traj.positions[-1], (n, 1)), times

    def _run_free(self, traj: JointTrajectory, rest_s: float | None = None) -> bool:
        """Is the timed trajectory (:meth:`_trajectory_rows`), then the arm resting at its
        end for ``rest_s`` (:meth:`_rest_rows`), clear of the moving target and pad? One
        check of both."""
        return self._rows_free(self._trajectory_rows(traj), self._rest_rows(traj, rest_s))

    def _rows_free(self, *rows: tuple[np.ndarray, np.ndarray]) -> bool:
        """Are all the configurations of ``rows`` (pairs of configurations (N, dof) and
        absolute times (N,) s) clear of the moving target and pad, in one check? True
        when there are none."""
        q = np.vstack([r[0] for r in rows])
        return not len(q) or bool(self._free_moving(q, np.concatenate([r[1] for r in rows])).all())

    def _guard(self, arm: ArmState) -> JointTrajectory | None:
        """A retreat when the cycle leaves the arm on its previous trajectory and that
        trajectory, or the arm resting at its end for ``guard_s``, would meet the target
        moving on; None when it would not (or no retreat is clear either).

        The retreats (:data:`RETREATS_M`) move the hand straight up, back along its
        approach axis or toward the base from where the arm is when the retreat takes
        effect; the last resort is a planned motion home, the target placed where it is
        then. Each is timed from the arm's velocity then and checked like a tracking
        motion, its rest for ``guard_s`` included. A search for a retreat is charged as one
        motion plan; the check alone, as a check (nothing on the budget clock). Under the
        measured clock the search stops at :attr:`ControllerConfig.measured_plan_s` of wall
        time, as a motion plan does."""
        t_check = time.perf_counter()
        cfg = self.cfg
        t_apply = arm.t + self.clock.charged_s + self.clock.budget("plan")
        rest = self.trajectory
        times = np.arange(t_apply, max(t_apply, rest.end_time), cfg.waypoint_dt_s)
        if len(times):
            running = (rest.positions_at(times), times)
            clear = self._rows_free(running, self._rest_rows(rest, cfg.guard_s))
        else:
            clear = self._rows_free(
                self._rest_rows(JointTrajectory.hold(rest.goal, t_apply), cfg.guard_s)
            )
        if clear:
            self.clock.charge("check", time.perf_counter() - t_check)
            self._lap("check", t_check)
            return None
        q0, v0 = rest.sample(t_apply)
        hand = fk(self.robot, q0)
        s = np.arange(1, RETREAT_WAYPOINTS + 1) / RETREAT_WAYPOINTS
        inward = -hand[:3, 3] * np.array([1.0, 1.0, 0.0])
        inward /= max(float(np.linalg.norm(inward)), 1e-9)
        deadline = self._measured_deadline(t_check)
        found = None
        for retreat in [*RETREATS_M, None]:
            if deadline is not None and time.perf_counter() >= deadline:
                break
            if retreat is None:  # the last resort
                if joint_distance(q0, self.robot.home) < EDGE_STEP_RAD:
                    break
                self._place_scene(self.pose_at(t_apply))
                path = self.planner.plan(q0, self.robot.home, deadline=deadline).path
                if path is None:
                    break
            else:
                up_m, back_m, in_m = retreat
                shift = np.array([0.0, 0.0, up_m]) - back_m * hand[:3, 2] + in_m * inward
                poses = np.repeat(hand[None], RETREAT_WAYPOINTS, axis=0)
                poses[:, :3, 3] += s[:, None] * shift
                qs = self._cartesian_ik(q0, poses)
                if qs is None:
                    continue
                path = np.vstack([q0, qs])
            traj = retime_path(t_apply, path, v0, self.robot, scene=self.scene, deadline=deadline)
            if self._run_free(traj, cfg.guard_s):
                found = traj
                break
        self.clock.charge("plan", time.perf_counter() - t_check)
        self._lap("check", t_check)
        return found

    def _trajectory_free(self, traj: JointTrajectory, ignore_target: bool = False) -> bool:
        """Is the timed trajectory collision-free against the *moving* target and pad?

        Configurations are checked at most ``EDGE_STEP_RAD`` apart, each with the target
        and pad placed where the predictor expects them at that configuration's time
        (``ignore_target``: the fingers are meant to touch it, as in the final approach).
        """
        q, times = self._trajectory_rows(traj)
        return bool(self._free_moving(q, times, ignore_target).all())

    @staticmethod
    def _trajectory_rows(traj: JointTrajectory) -> tuple[np.ndarray, np.ndarray]:
        """The configurations (N, dof) of the timed trajectory checked against the moving
        target, at most ``EDGE_STEP_RAD`` apart, its last included, and their absolute
        times (N,) s."""
        q = traj.positions
        step = np.max(np.abs(np.diff(q, axis=0)), axis=1)
        travelled = np.concatenate([[0.0], np.cumsum(step)])
        marks = np.unique(np.searchsorted(travelled, np.arange(0.0, travelled[-1], EDGE_STEP_RAD)))
        marks = np.append(marks, len(q) - 1)
        return q[marks], traj.t0 + marks * traj.dt

    # ------------------------------------------------------------------ grasping
    def _can_grasp(self, arm: ArmState) -> bool:
        """CANGRASP (:attr:`ControllerConfig.cangrasp`) on the current estimated (not
        predicted) object pose."""
        if self.current is None:
            return False
        cfg = self.cfg
        est = (self.pose_at(arm.t) if cfg.estimate_now else self.predictor.predict(0.0)).matrix()
        frames = self.grasps.pregrasps if cfg.cangrasp == "pregrasp" else self.grasps.grasps
        goal = est @ frames[self.current]
        ee = fk(self.robot, arm.q)
        d = float(np.linalg.norm(ee[:3, 3] - goal[:3, 3]))
        ang = float(np.degrees(angle_between_rotations(ee, goal)))
        self._trace.cangrasp_m, self._trace.cangrasp_deg = d, ang
        near = d <= cfg.cangrasp_backoff_factor * self.robot.backoff_m
        if near and ang <= cfg.cangrasp_angle_deg:
            return True
        if cfg.cangrasp != "grasp-or-joints" or self.planned_q_pre is None:
            return False
        if self.robot.original is None:
            raise DyngraspError(
                f"cangrasp grasp-or-joints needs {self.robot.name}'s original joint tolerance, "
                "which only the UR5 and the Mico have: use cangrasp grasp"
            )
        tol = self.robot.original.cangrasp_joint_tol_rad
        return bool(np.all(np.abs(arm.q - self.planned_q_pre) <= tol))

    def closing_time_s(self, grasp: int) -> float:
        """Time (s) the fingers need to close from open onto the grasp's width."""
        return self.robot.closing_time_s(float(self.grasps.width_m[grasp]))

    def _plan_final_approach(self, arm: ArmState) -> Command | None:
        """The final approach of :attr:`ControllerConfig.final_approach`, or None where
        its IK or its collision check fails (tracking goes on)."""
        t0 = time.perf_counter()
        if self.cfg.final_approach == "joint-linear":
            cmd = self._joint_linear_approach(arm)
        else:
            cmd = self._following_approach(arm)
        self._lap("approach", t0)
        return cmd

    def _commit(self, arm: ArmState, traj: JointTrajectory, close_at: float) -> Command:
        """The final approach ``traj`` committed: close at ``close_at``, judge after the
        hold."""
        self.trajectory = traj
        self.phase = "grasping"
        self.stats.grasp_time_s = arm.t
        g = self.current
        trace = self._trace
        trace.chosen = g
        trace.grasp = self.pose_at(close_at).matrix() @ self.grasps.grasps[g]
        trace.pregrasp = self.pose_at(arm.t).matrix() @ self.grasps.pregrasps[g]
        return Command(
            compute_s=self.clock.charged_s,
            status=Status.APPROACHING,
            trajectory=traj,
            close_at=close_at,
            done_at=traj.end_time + self.cfg.hold_s,
        )

    def _lift_poses(self, lifted_from: np.ndarray) -> tuple[list[float], list[np.ndarray]]:
        """The lift's waypoints: (durations s after the lift starts, TCP poses) straight up
        by ``lift_m`` (plus the conveyor's estimated rise, ``lift_over_rise``) from
        ``lifted_from`` over ``lift_s``."""
        cfg = self.cfg
        lift_m = cfg.lift_m
        if cfg.lift_over_rise:
            # a conveyor rising under the hand (z motion) must not catch up during the hold
            rise_mps = max(0.0, float(self.predictor.velocity()[2]))
            lift_m += rise_mps * (cfg.lift_s + cfg.hold_s)
        n_lift = max(2, int(np.ceil(cfg.lift_s / cfg.waypoint_dt_s)))
        times, poses = [], []
        for k in range(1, n_lift + 1):
            s = k / n_lift
            up = make_transform(np.eye(3), np.array([0.0, 0.0, lift_m * s]))
            times.append(cfg.lift_s * s)
            poses.append(up @ lifted_from)
        return times, poses

    def _joint_linear_approach(self, arm: ArmState) -> Command | None:
        """The original code's final approach, open loop and uncharged as it ran there:
        from the arm's configuration to the pre-grasp IK at the estimated present pose,
        joint-linear to the grasp IK at the pose predicted ``approach_horizon_s`` ahead,
        then on to the grasp at the pose predicted ``max(JOINT_LINEAR_CLOSE_S, closing
        time)`` later while the hand closes, then the lift (Cartesian waypoints, joint-
        linear between them) and the hold.

        The original commanded the pre-grasp IK as its first waypoint (the arm, within
        CANGRASP, was about there), as here under ``execution`` waypoints; under timed
        execution the arm gets there at its velocity limits, in at most
        ``align_fraction`` of the approach. The grasp is reached ``approach_horizon_s``
        after the start. Consecutive configurations may differ by
        at most ``4 max_waypoint_jump_rad`` (2 rad, the original's limit)."""
        cfg = self.cfg
        g = self.current
        t0 = arm.t
        t_arrive = t0 + cfg.approach_horizon_s
        follow = max(JOINT_LINEAR_CLOSE_S, self.closing_time_s(g))
        q0, _ = self.trajectory.sample(t0)
        grasp = self.grasps.grasps[g]
        poses = [
            self.pose_at(t0).matrix() @ self.grasps.pregrasps[g],
            self.pose_at(t_arrive).matrix() @ grasp,
            self.pose_at(t_arrive + follow).matrix() @ grasp,
        ]
        lift_times, lift_poses = self._lift_poses(poses[-1])
        jump = 4 * cfg.max_waypoint_jump_rad
        qs = self._cartesian_ik(q0, np.array(poses + lift_poses), max_jump_rad=jump)
        if qs is None:
            return None
        if cfg.execution == "waypoints":
            speed = 0.0  # the pre-grasp IK commanded at once
        else:
            speed = np.max(np.abs(qs[0] - q0) / self.robot.max_velocity)
        t_pre = min(max(float(speed), EXECUTION_DT), cfg.align_fraction * cfg.approach_horizon_s)
        approach = [t_pre, cfg.approach_horizon_s, cfg.approach_horizon_s + follow]
        times = np.array([0.0, *approach, *(approach[-1] + np.array(lift_times))])
        traj = _joint_linear(t0, times, np.vstack([q0, qs]))
        if not self._trajectory_free(traj, ignore_target=True):
            return None
        return self._commit(arm, traj, close_at=t_arrive)

    def _following_approach(self, arm: ArmState) -> Command | None:
        """Approach, close while following the target, lift and hold: one open-loop plan
        in the object's predicted frame."""
        cfg = self.cfg
        g = self.current
        t_plan = time.perf_counter()
        t_start = arm.t + self.clock.budget("plan")
        t_arrive = arm.t + cfg.approach_horizon_s
        follow = max(cfg.close_follow_s, self.closing_time_s(g))
        q0, _ = self.trajectory.sample(t_start)
        start = fk(self.robot, q0)
        grasp = self.grasps.grasps[g]
        pregrasp = self.grasps.pregrasps[g]
        # Waypoints are planned in the object's predicted moving frame: first align with
        # the pre-grasp, then advance along the approach axis to the grasp.
        start_rel = invert_transform(self.pose_at(t_start).matrix()) @ start
        n_app = max(4, int(np.ceil((t_arrive - t_start) / cfg.waypoint_dt_s)))
        n_follow = max(1, int(np.ceil(follow / cfg.waypoint_dt_s)))
        s = np.arange(1, n_app + 1) / n_app
        align = s <= cfg.align_fraction
        rel = np.empty((n_app + n_follow, 4, 4))
        rel[:n_app][align] = _interpolate_poses(start_rel, pregrasp, s[align] / cfg.align_fraction)
        advance = (s[~align] - cfg.align_fraction) / (1.0 - cfg.align_fraction)
        rel[:n_app][~align] = _interpolate_poses(pregrasp, grasp, advance)
        rel[n_app:] = grasp
        t_way = np.concatenate(
            [
                t_start + s * (t_arrive - t_start),
                t_arrive + follow * np.arange(1, n_follow + 1) / n_follow,
            ]
        )
        poses = list(self.object_matrices_at(t_way) @ rel)
        times = [0.0, *(t_way - t_start)]
        lift_times, lift_poses = self._lift_poses(poses[-1])
        times += list(times[-1] + np.array(lift_times))
        poses += lift_poses
        qs = self._cartesian_ik(q0, np.array(poses))
        self.stats.plan_ms.append(1e3 * (time.perf_counter() - t_plan))
        self.clock.charge("plan", time.perf_counter() - t_plan)
        if qs is None:
            return None
        traj = JointTrajectory.from_waypoints(t_start, np.array(times), np.vstack([q0, qs]))
        if not self._trajectory_free(traj, ignore_target=True):
            return None
        return self._commit(arm, traj, close_at=t_arrive)

    def _cartesian_ik(
        self, q0: np.ndarray, poses: np.ndarray, max_jump_rad: float | None = None
    ) -> np.ndarray | None:
        """IK along a Cartesian path (:func:`~dyngrasp.robots.solve_ik_path`), each
        waypoint's solution nearest the previous one; None where one has no solution or
        its solution is more than ``max_jump_rad`` (default ``max_waypoint_jump_rad``)
        from the previous one."""
        jump = self.cfg.max_waypoint_jump_rad if max_jump_rad is None else max_jump_rad
        return solve_ik_path(self.robot, poses, q0, jump)


def _joint_linear(t0: float, times: np.ndarray, q: np.ndarray) -> JointTrajectory:
    """The joint-linear trajectory through waypoints ``q`` (K, dof) at ``times`` (K,)
    relative to ``t0``, sampled every execution step, at rest at the end."""
    dt = EXECUTION_DT
    ts = np.arange(0.0, times[-1] + 1e-9, dt)
    pos = np.stack([np.interp(ts, times, q[:, j]) for j in range(q.shape[1])], axis=1)
    seg = np.clip(np.searchsorted(times, ts, side="right") - 1, 0, len(times) - 2)
    span = np.maximum(np.diff(times), 1e-9)
    vel = (np.diff(q, axis=0) / span[:, None])[seg]
    vel[-1] = 0.0
    return JointTrajectory(t0, dt, pos, vel)


def _interpolate_poses(a: np.ndarray, b: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Poses (N, 4, 4) between ``a`` and ``b`` at fractions ``s`` (N,): linear position,
    slerp rotation."""
    q = quat_slerp(matrix_to_quat(a[:3, :3]), matrix_to_quat(b[:3, :3]), s)
    position = (1 - s)[:, None] * a[:3, 3] + s[:, None] * b[:3, 3]
    return make_transform(quat_to_matrix(q), position)
