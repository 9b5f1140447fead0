"""Grasp attempts on a moving object: the training data of the motion-aware model.

The scene is :class:`dyngrasp.grasps.floating.FloatingGripper`'s (the world's floor, pad,
object model, finger geometry, friction, force and speed, 1/240 s steps, 150 solver
iterations, cone friction) with the pad made a moving conveyor as in
:mod:`dyngrasp.sim.world`: a 0.1 kg pad, not touching the floor, dragged by a fixed
constraint along a straight line at constant velocity, the object riding on it by
friction.

Two data protocols (:data:`DATA_PROTOCOLS`), one per execution protocol.

``paper``, the paper's: the hand does not follow the object. It starts at the
pre-grasp, placed on the object's pose at the start of the attempt, and moves to the
grasp in the world while the object moves on; it closes where it arrived and lifts. What
is learnt is how a grasp tolerates the object moving *relative to the hand*: at the end
of the approach the object has moved ``v * approach_s`` (up to 5 cm) along its direction
of motion, so a grasp whose fingers straddle the motion, or whose palm faces it, can
still close on the object, and one approaching from behind closes on empty space. At
run time the hand follows the predicted motion and the relative motion is the tracking
error, which grows with the speed and lies mostly along the motion (prediction error,
the arm lagging its trajectory); the label ranks grasps by their tolerance of exactly
that error, at its largest scale.

``dyngrasp``, the approach the controller executes (``approach`` "follow" with
``tracking``): the hand follows the object, and what it meets is the arm's tracking
error as measured in trials (:mod:`dyngrasp.quality.tracking`). Each attempt replays a
trace of the hand's offset from the pre-grasp over the last seconds before CANGRASP
(drawn among the traces of closest conveyor speed), with the object's estimate off by
that trial's estimate error; then, from where the trace ends, the controller's final
approach: align with the believed pre-grasp over ``align_fraction`` of ``approach_s``,
advance to the grasp, close while following, lift and hold. What is learnt is which
grasps tolerate that error (most failures are knock-overs by a finger while the trace
plays). The errors are hidden from the features, so these labels are draws of a
probability that the network estimates; the solver runs to the trial world's residual
threshold.

Under ``paper``, each label is a deterministic function of the features (grasp, pre-grasp, speed,
direction in the object frame): PyBullet is deterministic and nothing else is random.
Run-time errors are options, 0 by default (``noise_xy_m``, ``noise_yaw_rad``,
``lag_s``, ``speed_error``, ``heading_error_rad``), with ``hand_follow``, the fraction of
the object's velocity the hand follows (0, the paper's; 1: exact tracking). Drawn at
random and hidden from the features, such errors make the label depend on what the
network cannot see, so the paper's protocol keeps them at 0; and a hand tracking the
object exactly sees it at rest in its moving frame, the physics of a static grasp, where
the label carries nothing about the motion. The ``dyngrasp`` protocol draws its errors
from trials on purpose: there the label estimates a probability over the errors the
controller actually makes.

One attempt (:meth:`MovingPadGripper.attempt`), world frame, z up (``paper``; the
``dyngrasp`` attempt differs in steps 2 and 3 as above):

1. the object rests at the pad's centre with no yaw; pad and object start with the
   attempt's planar velocity (speed uniform in [``speed_min_mps``, ``speed_max_mps``],
   direction uniform in [0, 2 pi) in the world) and ride for ``settle_s``;
2. the hand's *belief* of the object pose is the actual pose then (displaced by the
   optional errors); the belief moves on with ``hand_follow`` times the velocity;
3. the open hand starts at the pre-grasp in the believed frame and moves at constant
   speed to the grasp in ``approach_s``, keeping its orientation;
4. it closes for the controller's closing time
   (:meth:`DynamicGraspController.closing_time_s`: the finger travel onto the grasp's
   width at the finger speed plus 0.1 s, at least ``close_min_s``);
5. it lifts ``lift_m`` straight up in ``lift_s`` (cosine speed profile) and stops moving
   sideways (as the controller's lift), then holds ``hold_s``;
6. success: the object's lowest point is at least ``dyngrasp.sim.judge.LIFT_MIN_M``
   above the pad's top face and both fingers touch it.

An attempt stops early once it has failed: the object knocked over (tipped more than
``dyngrasp.sim.judge.TARGET_TIP_RAD`` or off the pad, checked every
``KNOCK_CHECK_STEPS`` steps of the approach and close), a finger not touching the object
after the close, or the object not lifted after the lift. The features' direction is the
motion's direction in the *believed* object frame, as at run time (the velocity estimate
in the estimated frame).

Attempt ``k`` uses grasp ``k mod N`` of the database (attempts spread uniformly over the
grasps) and draws its speed, direction and errors from
``numpy.random.default_rng([seed, k])``, so it is reproducible on its own and a larger
collection with the same parameters reuses a smaller one's attempts. Chunks of
``chunk`` attempts run on a :class:`dyngrasp.jobs.Runner` whose per-process state is a
:class:`MovingPadGripper` and are saved atomically as ``chunk_<start>_<stop>.npz`` under
``cache_dir('quality')``, in a directory named by a hash of the parameters and the
database's contents, so an interrupted collection resumes.
"""

from __future__ import annotations

import functools
import hashlib
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from dyngrasp.bullet import drive_fingers
from dyngrasp.bullet import pybullet as p
from dyngrasp.files import cache_dir
from dyngrasp.geometry import (
    axis_angle_matrix,
    make_transform,
    matrix_to_quat,
    quat_slerp,
    quat_to_matrix,
    rotation_z,
)
from dyngrasp.grasps.floating import FloatingGripper
from dyngrasp.grasps.grasp_set import GraspSet
from dyngrasp.jobs import Arrays, Chunk, ProgressView, Runner, load_npz, params_key
from dyngrasp.objects.models import ObjectModel
from dyngrasp.physical import PAD_FRICTION, PAD_MASS_KG, PAD_MAX_FORCE_N, PAD_SIZE_M
from dyngrasp.pipeline.clock import BUDGET_S
from dyngrasp.pipeline.config import ControllerConfig
from dyngrasp.quality import tracking
from dyngrasp.quality.tracking import TrackingSample
from dyngrasp.robots import RobotSpec, get_robot
from dyngrasp.robots.spec import CLOSE_EXTRA_S
from dyngrasp.sim.judge import FELL_OFF_PAD_M, LIFT_MIN_M, TARGET_TIP_RAD
from dyngrasp.sim.world import SOLVER_RESIDUAL_THRESHOLD, TIME_STEP

COLLECT_VERSION = 3
#: The hand's approaches of an attempt (:attr:`CollectConfig.approach`).
APPROACHES = ("straight", "follow")
#: Outcome codes of an attempt.
OUTCOMES = ("success", "no_contact", "not_lifted", "dropped", "knocked_over")
#: Steps between the knocked-over checks of the approach and close (20 Hz).
KNOCK_CHECK_STEPS = 12


@dataclass(frozen=True)
class CollectConfig:
    """The parameters of a collection (times s, distances m, speeds m/s, angles rad)."""

    n_attempts: int = 10_000
    seed: int = 0
    speed_min_mps: float = 0.005
    speed_max_mps: float = 0.05
    settle_s: float = 0.1
    approach_s: float = 1.0
    close_min_s: float = 0.1
    close_extra_s: float = CLOSE_EXTRA_S
    lift_m: float = 0.1
    lift_s: float = 1.0
    hold_s: float = 0.25
    hand_follow: float = 0.0
    noise_xy_m: float = 0.0
    noise_yaw_rad: float = 0.0
    lag_s: float = 0.0
    speed_error: float = 0.0
    heading_error_rad: float = 0.0
    chunk: int = 50
    #: How the hand reaches the grasp (:data:`APPROACHES`): "straight", from the pre-grasp
    #: in the believed frame straight to the grasp over ``approach_s`` (the paper's);
    #: "follow", the controller's final approach: from where the hand is (the end of its
    #: tracking trace under ``tracking``, else the believed pre-grasp), align with the
    #: believed pre-grasp over ``align_fraction`` of ``approach_s``, then advance to the
    #: grasp, all in the believed moving frame.
    approach: str = "straight"
    align_fraction: float = 0.5
    #: Replay a tracking trace of the robot measured in trials before the approach, and
    #: offset the belief by that trial's estimate error (:mod:`dyngrasp.quality.tracking`;
    #: "follow" only).
    tracking: bool = False
    #: The solver's residual threshold; None: PyBullet's default (1e-7).
    solver_residual: float | None = None

    def __post_init__(self) -> None:
        if self.approach not in APPROACHES:
            raise ValueError(f"approach {self.approach!r}: choose one of {APPROACHES}")
        if self.tracking and self.approach != "follow":
            raise ValueError("tracking errors need approach 'follow'")
        if not 0.0 < self.align_fraction < 1.0:
            raise ValueError(f"align_fraction {self.align_fraction} must be in (0, 1)")

    def key(self, database_digest: str, traces_digest: str | None = None) -> str:
        """A hash of everything that decides an attempt's outcome (not its count): the
        parameters, the grasp database's digest and, under ``tracking``, the traces'."""
        d = asdict(self)
        d.pop("n_attempts")
        d["version"] = COLLECT_VERSION
        d["database"] = database_digest
        if self.tracking:
            d["traces"] = traces_digest
        return params_key(d, 16)


def _dyngrasp_data() -> CollectConfig:
    """The attempts of the ``dyngrasp`` protocol: the controller's final approach (its
    defaults: the approach from the plan's start, the budget clock's plan charge after
    CANGRASP, to the arrival; the alignment; the close while following; the lift) with
    the hand following the object's motion and the trials' measured tracking errors, on
    the trial world's solver threshold."""
    cfg = ControllerConfig()
    return CollectConfig(
        approach_s=cfg.approach_horizon_s - BUDGET_S["plan"],
        close_min_s=cfg.close_follow_s,
        lift_m=cfg.lift_m,
        lift_s=cfg.lift_s,
        hand_follow=1.0,
        approach="follow",
        align_fraction=cfg.align_fraction,
        tracking=True,
        solver_residual=SOLVER_RESIDUAL_THRESHOLD,
    )


#: The attempts of each execution protocol: ``paper``, the paper's data protocol (the hand
#: from the pre-grasp straight to the grasp while the object moves on); ``dyngrasp``, the
#: approach the controller executes (:func:`_dyngrasp_data`).
DATA_PROTOCOLS: dict[str, CollectConfig] = {
    "paper": CollectConfig(),
    "dyngrasp": _dyngrasp_data(),
}


def database_digest(grasps: GraspSet) -> str:
    """A hash of a grasp set's poses and widths (what attempts depend on)."""
    h = hashlib.sha256()
    for a in (grasps.grasps, grasps.pregrasps, grasps.width_m):
        h.update(np.ascontiguousarray(a, np.float64).tobytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class AttemptParams:
    """Attempt ``index``: grasp ``grasp`` of the database, ``speed_mps``, world direction
    ``direction_world_rad``, belief noise ``dx_m, dy_m, dyaw_rad``."""

    index: int
    grasp: int
    speed_mps: float
    direction_world_rad: float
    dx_m: float
    dy_m: float
    dyaw_rad: float
    lag_s: float = 0.0
    speed_factor: float = 1.0
    heading_offset_rad: float = 0.0
    #: The row of the tracking-error sample drawn (-1: none) and the axis (unit, TCP
    #: frame) of the hand's orientation error.
    tracking_row: int = -1
    tracking_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)

    @property
    def direction_obj_rad(self) -> float:
        """The direction (rad, [0, 2 pi)) in the believed object frame (its yaw is the
        noise ``dyaw`` since the object rests with no yaw)."""
        return float(np.mod(self.direction_world_rad - self.dyaw_rad, 2.0 * np.pi))


def attempt_params(
    cfg: CollectConfig, index: int, n_grasps: int, sample: TrackingSample | None = None
) -> AttemptParams:
    """The parameters of attempt ``index`` (reproducible from ``cfg.seed`` and ``index``);
    ``sample``: the tracking errors drawn from under ``cfg.tracking``."""
    rng = np.random.default_rng([int(cfg.seed), int(index)])
    speed = rng.uniform(cfg.speed_min_mps, cfg.speed_max_mps)
    direction = rng.uniform(0.0, 2.0 * np.pi)
    dx, dy = rng.uniform(-1.0, 1.0, 2) * cfg.noise_xy_m
    dyaw = rng.uniform(-1.0, 1.0) * cfg.noise_yaw_rad
    lag = rng.uniform(-1.0, 1.0) * cfg.lag_s
    factor = 1.0 + rng.uniform(-1.0, 1.0) * cfg.speed_error
    heading = rng.uniform(-1.0, 1.0) * cfg.heading_error_rad
    row, axis = -1, (0.0, 0.0, 1.0)
    if cfg.tracking:
        if sample is None:
            raise ValueError("cfg.tracking needs the tracking-error sample")
        row = tracking.draw(sample, float(speed), rng)
        a = rng.normal(size=3)
        axis = tuple(float(x) for x in a / np.linalg.norm(a))
    return AttemptParams(
        int(index),
        int(index % n_grasps),
        float(speed),
        float(direction),
        float(dx),
        float(dy),
        float(dyaw),
        float(lag),
        float(factor),
        float(heading),
        row,
        axis,
    )


@dataclass(frozen=True)
class AttemptResult:
    """``success``; ``outcome`` an index into :data:`OUTCOMES`; ``steps`` simulated."""

    success: bool
    outcome: int
    steps: int


def _pose(t: np.ndarray) -> tuple[list[float], list[float]]:
    return t[:3, 3].tolist(), matrix_to_quat(t[:3, :3]).tolist()


class MovingPadGripper(FloatingGripper):
    """:class:`FloatingGripper` with the pad turned into the world's moving conveyor pad
    (0.1 kg, dragged by a fixed constraint, no floor contact). Reused across attempts."""

    def __init__(
        self,
        robot: RobotSpec,
        object_name: str,
        model: ObjectModel | None = None,
        solver_residual: float | None = None,
    ):
        """``solver_residual``: the solver's residual threshold (None: PyBullet's)."""
        super().__init__(robot, object_name, model)
        c = self.client
        if solver_residual is not None:
            p.setPhysicsEngineParameter(solverResidualThreshold=solver_residual, physicsClientId=c)
        p.removeBody(self.pad, physicsClientId=c)
        half = [s / 2 for s in PAD_SIZE_M]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        self.pad = p.createMultiBody(PAD_MASS_KG, col, -1, [0, 0, half[2]], physicsClientId=c)
        p.changeDynamics(self.pad, -1, lateralFriction=PAD_FRICTION, physicsClientId=c)
        p.setCollisionFilterPair(self.pad, self.floor, -1, -1, 0, physicsClientId=c)
        self.pad_constraint = p.createConstraint(
            self.pad, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], [0, 0, half[2]],
            physicsClientId=c,
        )  # fmt: skip
        self.pad_centre_z = half[2]

    # ------------------------------------------------------------------ helpers
    def _pad_to(self, xy: np.ndarray) -> None:
        p.changeConstraint(
            self.pad_constraint,
            [float(xy[0]), float(xy[1]), self.pad_centre_z],
            maxForce=PAD_MAX_FORCE_N,
            physicsClientId=self.client,
        )

    def _fingers(self, target: np.ndarray) -> None:
        drive_fingers(self.hand, self.finger_idx, target, self.robot, self.client)

    def _touching(self) -> bool:
        c = self.client
        return all(
            len(p.getContactPoints(self.hand, self.object, j, -1, physicsClientId=c)) > 0
            for j in self.finger_idx
        )

    def _pad_top_z(self) -> float:
        pos = p.getBasePositionAndOrientation(self.pad, physicsClientId=self.client)[0]
        return float(pos[2]) + PAD_SIZE_M[2] / 2

    def _knocked_over(self) -> bool:
        """Has the object tipped over (its z axis more than TARGET_TIP_RAD from the
        world's z, as it started) or fallen off the pad?"""
        quat = p.getBasePositionAndOrientation(self.object, physicsClientId=self.client)[1]
        up = quat_to_matrix(np.asarray(quat, float))[2, 2]
        tipped = up < np.cos(TARGET_TIP_RAD)
        return bool(tipped or self._lowest_z() < self._pad_top_z() - FELL_OFF_PAD_M)

    def _lowest_z(self) -> float:
        return float(p.getAABB(self.object, -1, physicsClientId=self.client)[0][2])

    def closing_time_s(self, width_m: float, cfg: CollectConfig) -> float:
        """The controller's closing time (s) onto an object ``width_m`` (m) wide."""
        return max(cfg.close_min_s, self.robot.closing_time_s(width_m, cfg.close_extra_s))

    def _drive_pose(self, tcp_world: np.ndarray) -> None:
        """Drive the hand's constraint toward the TCP pose ``tcp_world`` (4x4, world)."""
        self._hold(*_pose(tcp_world @ self.base_in_tcp))

    @staticmethod
    def _trace_poses(
        pregrasp_true: np.ndarray, vel3: list[float], a: AttemptParams, sample: TrackingSample
    ) -> np.ndarray:
        """The TCP poses (K, 4, 4; world, at the attempt's start, one per physics step)
        of the sampled trace of the arm's tracking before CANGRASP: the pre-grasp at the
        true object pose ``pregrasp_true`` moved by the trace's offsets and turned by its
        angles about ``a.tracking_axis`` (:mod:`dyngrasp.quality.tracking`)."""
        rot = pregrasp_true[:3, :3]
        row = a.tracking_row
        offset = tracking.hand_offset(sample, row, rot.T @ np.asarray(vel3, float), a.speed_mps)
        n = len(offset)
        per = tracking.trace_steps()
        first = n - int(sample.valid[row])
        at = first + np.arange((n - 1 - first) * per + 1) / per
        grid = np.arange(n)
        off = np.stack([np.interp(at, grid, offset[:, j]) for j in range(3)], axis=1)
        angle = np.interp(at, grid, sample.hand_angle_rad[row])
        turn = axis_angle_matrix(np.asarray(a.tracking_axis, float), angle)
        out = np.tile(np.eye(4), (len(at), 1, 1))
        out[:, :3, :3] = rot @ turn
        out[:, :3, 3] = pregrasp_true[:3, 3] + off @ rot.T
        return out

    # ------------------------------------------------------------------ attempt
    def attempt(
        self,
        grasp: np.ndarray,
        pregrasp: np.ndarray,
        width_m: float,
        a: AttemptParams,
        cfg: CollectConfig,
        sample: TrackingSample | None = None,
    ) -> AttemptResult:
        """One attempt of ``grasp``/``pregrasp`` (4x4 TCP poses in the object frame) with
        the motion and noise of ``a`` (its tracking errors from ``sample``); see the
        module docstring."""
        c = self.client
        start_steps = self.steps
        vel = a.speed_mps * np.array([np.cos(a.direction_world_rad), np.sin(a.direction_world_rad)])
        vel3 = [float(vel[0]), float(vel[1]), 0.0]
        # Pad and object at rest relative to each other, already moving.
        p.resetBasePositionAndOrientation(
            self.pad, [0, 0, self.pad_centre_z], [0, 0, 0, 1], physicsClientId=c
        )
        p.resetBaseVelocity(self.pad, vel3, [0, 0, 0], physicsClientId=c)
        p.resetBasePositionAndOrientation(
            self.object, [0, 0, self.rest_z], [0, 0, 0, 1], physicsClientId=c
        )
        p.resetBaseVelocity(self.object, vel3, [0, 0, 0], physicsClientId=c)
        # The hand waits far away while the object settles.
        self.place_hand(make_transform(np.eye(3), np.array([0.0, 0.0, 2.0])))
        t = 0.0

        def step() -> None:
            nonlocal t
            t += TIME_STEP
            self._pad_to(vel * t)
            p.stepSimulation(physicsClientId=c)
            self.steps += 1

        for _ in range(max(1, int(round(cfg.settle_s / TIME_STEP)))):
            step()
        pos, quat = p.getBasePositionAndOrientation(self.object, physicsClientId=c)
        actual = make_transform(quat_to_matrix(np.asarray(quat, float)), np.asarray(pos, float))
        if a.tracking_row >= 0:
            shift = tracking.belief_offset(sample, a.tracking_row, a.direction_world_rad)
        else:
            lag = -vel * a.lag_s
            shift = np.array([a.dx_m + lag[0], a.dy_m + lag[1], 0.0])
        belief = make_transform(np.eye(3), shift) @ actual
        belief = belief @ make_transform(rotation_z(a.dyaw_rad), np.zeros(3))
        t0 = t
        g_w = belief @ np.asarray(grasp, float)
        pg_w = belief @ np.asarray(pregrasp, float)
        base_rot = g_w[:3, :3] @ self.base_in_tcp[:3, :3]
        base_quat = matrix_to_quat(base_rot).tolist()
        base_offset = g_w[:3, :3] @ self.base_in_tcp[:3, 3]

        def drive(tcp_pos: np.ndarray) -> None:
            self._hold((tcp_pos + base_offset).tolist(), base_quat)
            step()

        heading = a.direction_world_rad + a.heading_offset_rad
        follow = cfg.hand_follow * a.speed_factor * a.speed_mps
        vel_belief = follow * np.array([np.cos(heading), np.sin(heading)])

        def moving(position: np.ndarray) -> np.ndarray:
            """A belief-frame point, carried by the believed motion to the next step."""
            shift = vel_belief * (t + TIME_STEP - t0)
            return position + np.array([shift[0], shift[1], 0.0])

        path = pg_w[None]
        if a.tracking_row >= 0:
            path = self._trace_poses(actual @ np.asarray(pregrasp, float), vel3, a, sample)
        first = path[0].copy()
        first[:3, 3] = moving(first[:3, 3]) - np.append(vel_belief * TIME_STEP, 0.0)
        self.place_hand(first)
        vb3 = [float(vel_belief[0]), float(vel_belief[1]), 0.0]
        p.resetBaseVelocity(self.hand, vb3, [0, 0, 0], physicsClientId=c)
        for k, tcp in enumerate(path[1:], start=1):
            self._drive_pose(make_transform(tcp[:3, :3], moving(tcp[:3, 3])))
            step()
            if k % KNOCK_CHECK_STEPS == 0 and self._knocked_over():
                return AttemptResult(False, 4, self.steps - start_steps)
        start = path[-1]
        n_app = max(1, int(round(cfg.approach_s / TIME_STEP)))
        q_start, q_pre = matrix_to_quat(start[:3, :3]), matrix_to_quat(pg_w[:3, :3])
        for k in range(1, n_app + 1):
            s = k / n_app
            if cfg.approach == "straight":
                drive(moving((1.0 - s) * pg_w[:3, 3] + s * g_w[:3, 3]))
            elif s <= cfg.align_fraction:
                f = s / cfg.align_fraction
                tcp = make_transform(
                    quat_to_matrix(quat_slerp(q_start, q_pre, f)),
                    moving((1.0 - f) * start[:3, 3] + f * pg_w[:3, 3]),
                )
                self._drive_pose(tcp)
                step()
            else:
                f = (s - cfg.align_fraction) / (1.0 - cfg.align_fraction)
                drive(moving((1.0 - f) * pg_w[:3, 3] + f * g_w[:3, 3]))
            if k % KNOCK_CHECK_STEPS == 0 and self._knocked_over():
                return AttemptResult(False, 4, self.steps - start_steps)

        self._fingers(self.robot.gripper_closed)
        n_close = max(1, int(round(self.closing_time_s(width_m, cfg) / TIME_STEP)))
        for k in range(1, n_close + 1):
            drive(moving(g_w[:3, 3]))
            if k % KNOCK_CHECK_STEPS == 0 and self._knocked_over():
                return AttemptResult(False, 4, self.steps - start_steps)
        if not self._touching():
            return AttemptResult(False, 1, self.steps - start_steps)

        top = moving(g_w[:3, 3]) - np.append(vel_belief * TIME_STEP, 0.0)
        n_lift = max(1, int(round(cfg.lift_s / TIME_STEP)))
        for k in range(1, n_lift + 1):
            up = 0.5 * (1.0 - np.cos(np.pi * k / n_lift)) * cfg.lift_m
            drive(top + np.array([0.0, 0.0, up]))
        pad_top = self._pad_top_z()
        if self._lowest_z() < pad_top + LIFT_MIN_M:
            return AttemptResult(False, 2, self.steps - start_steps)
        top = top + np.array([0.0, 0.0, cfg.lift_m])
        for _ in range(max(1, int(round(cfg.hold_s / TIME_STEP)))):
            drive(top)
        held = self._lowest_z() >= pad_top + LIFT_MIN_M and self._touching()
        return AttemptResult(bool(held), 0 if held else 3, self.steps - start_steps)


# ---------------------------------------------------------------------- collection
CHUNK_ARRAYS = (
    "index",
    "grasp",
    "speed_mps",
    "direction_world_rad",
    "direction_obj_rad",
    "dx_m",
    "dy_m",
    "dyaw_rad",
    "tracking_row",
    "success",
    "outcome",
    "steps",
    "seconds",
)


def _run_chunk(
    gripper: MovingPadGripper, grasps: GraspSet, cfg: CollectConfig, indices: range
) -> dict[str, np.ndarray]:
    rows: dict[str, list] = {k: [] for k in CHUNK_ARRAYS}
    sample = _tracking_sample(gripper.robot.name) if cfg.tracking else None
    for i in indices:
        a = attempt_params(cfg, i, len(grasps), sample)
        t = time.perf_counter()
        r = gripper.attempt(
            grasps.grasps[a.grasp],
            grasps.pregrasps[a.grasp],
            grasps.width_m[a.grasp],
            a,
            cfg,
            sample,
        )
        values = {
            "index": a.index,
            "grasp": a.grasp,
            "speed_mps": a.speed_mps,
            "direction_world_rad": a.direction_world_rad,
            "direction_obj_rad": a.direction_obj_rad,
            "dx_m": a.dx_m,
            "dy_m": a.dy_m,
            "dyaw_rad": a.dyaw_rad,
            "tracking_row": a.tracking_row,
            "success": r.success,
            "outcome": r.outcome,
            "steps": r.steps,
            "seconds": time.perf_counter() - t,
        }
        for k in CHUNK_ARRAYS:
            rows[k].append(values[k])
    dtypes = {"index": np.int64, "grasp": np.int64, "success": bool, "outcome": np.int8}
    dtypes["tracking_row"] = np.int64
    dtypes["steps"] = np.int64
    return {k: np.asarray(v, dtypes.get(k, np.float64)) for k, v in rows.items()}


@functools.cache
def _tracking_sample(robot: str) -> TrackingSample:
    """The committed tracking-error sample of ``robot``, loaded once per process."""
    return TrackingSample.load(robot)


def _attempt_job(gripper: MovingPadGripper, args: tuple) -> Arrays:
    """The attempts ``start`` to ``stop`` of ``args`` = (grasps, cfg, start, stop)."""
    grasps, cfg, start, stop = args
    return _run_chunk(gripper, grasps, cfg, range(start, stop))


def _load_attempts(folder: Path, chunk: Chunk) -> Arrays | None:
    """A chunk's saved attempts: its own file, else the first (by name) chunk file of a
    collection with a larger count that starts at the same attempt (its leading rows)."""
    _, _, start, stop = chunk.args
    paths = [folder / f"{chunk.name}.npz", *sorted(folder.glob(f"chunk_{start:07d}_*.npz"))]
    for path in paths:
        data = load_npz(path, CHUNK_ARRAYS)
        if data is not None and len(data["index"]) >= stop - start:
            return {k: v[: stop - start] for k, v in data.items()}
    return None


def collection_key(robot: str, cfg: CollectConfig, grasps: GraspSet) -> str:
    """:meth:`CollectConfig.key` of a collection of ``robot`` over ``grasps`` (with the
    digest of the robot's traces under ``cfg.tracking``)."""
    traces = _tracking_sample(robot).digest() if cfg.tracking else None
    return cfg.key(database_digest(grasps), traces)


def collection_dir(robot: str, object_name: str, cfg: CollectConfig, grasps: GraspSet) -> Path:
    """The checkpoint directory of a collection under ``cache_dir('quality')``."""
    return cache_dir("quality", f"{robot}_{object_name}_{collection_key(robot, cfg, grasps)}")


def collect(
    robot: str | RobotSpec,
    object_name: str,
    grasps: GraspSet,
    cfg: CollectConfig,
    workers: int = 1,
    progress: bool | ProgressView = True,
    log: Callable[[str], None] | None = None,
    folder: str | Path | None = None,
) -> dict[str, np.ndarray]:
    """Run (or resume) ``cfg.n_attempts`` attempts over ``grasps``; returns the arrays of
    :data:`CHUNK_ARRAYS` (one entry per attempt, in attempt order). ``seconds`` is each
    attempt's wall time (s) when it ran (a resumed chunk keeps its own). Checkpoints go
    to ``folder`` (default: :func:`collection_dir`). ``workers`` processes run the
    chunks (1: in this process, in attempt order); ``log`` gets a line per chunk run."""
    spec = get_robot(robot) if isinstance(robot, str) else robot
    if len(grasps) == 0:
        raise ValueError(f"no grasps of {object_name} for {spec.name}")
    if folder is None:
        folder = collection_dir(spec.name, object_name, cfg, grasps)
    chunks = []
    for start in range(0, cfg.n_attempts, cfg.chunk):
        stop = min(start + cfg.chunk, cfg.n_attempts)
        chunks.append(
            Chunk(f"chunk_{start:07d}_{stop:07d}", (grasps, cfg, start, stop), stop - start)
        )

    def done(chunk: Chunk, data: Arrays) -> None:
        if log is not None:
            _, _, start, stop = chunk.args
            log(f"attempts {start}-{stop}: {int(data['success'].sum())} successes")

    state = (spec, object_name, None, cfg.solver_residual)
    with Runner(MovingPadGripper, state, workers) as runner:
        out = runner.run(
            _attempt_job,
            chunks,
            folder,
            load=_load_attempts,
            progress=progress,
            desc=f"{spec.name}/{object_name} motion attempts",
            unit="attempt",
            on_done=done,
        )
    return {k: np.concatenate([d[k] for d in out.arrays]) for k in CHUNK_ARRAYS}


__all__ = [
    "OUTCOMES",
    "AttemptParams",
    "AttemptResult",
    "CollectConfig",
    "DATA_PROTOCOLS",
    "MovingPadGripper",
    "attempt_params",
    "collect",
    "collection_dir",
    "collection_key",
    "database_digest",
]
