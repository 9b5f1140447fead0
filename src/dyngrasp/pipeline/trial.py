"""One trial: the simulator drives the controller, and the judge decides.

The loop, at 240 Hz of simulated time:

* every 1/``pose_rate_hz`` s the target's pose is observed and given to the controller;
* when the controller is idle it runs a cycle on the measured arm state; the cycle's
  charged computation time passes in the world while the arm keeps executing its previous
  trajectory; then the new trajectory takes over (it starts where the old one is then);
* the pad moves along its path, the judge watches for collisions, knock-overs and physics
  blow-ups, and after the hold it checks the lift.

A trial is reproducible from its task line: the world, the planner's randomness and the
IK seeds all derive from ``task.seed`` (the measured clock excepted).

Observers (:class:`TrialObserver`: a recording, the live window) watch the loop: they are
told of the world and controller, of every observation delivered, every command and every
physics step, and change none of them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Protocol

import numpy as np

from dyngrasp.bullet import pybullet as p
from dyngrasp.geometry import Pose, angle_between_rotations, invert_transform
from dyngrasp.motions import Task
from dyngrasp.options import TrialOptions
from dyngrasp.pipeline.clock import ComputeClock
from dyngrasp.pipeline.controller import (
    ArmState,
    Command,
    ControllerConfig,
    DynamicGraspController,
    Status,
)
from dyngrasp.pipeline.methods import Method, get_method
from dyngrasp.pipeline.result import TrialResult
from dyngrasp.planning.scene import release_scene, scene_for_task
from dyngrasp.planning.trajectory import JointTrajectory
from dyngrasp.prediction.factory import predictor_for_sensor
from dyngrasp.robots import fk, get_robot
from dyngrasp.sim import judge
from dyngrasp.sim.perception import PoseSensor
from dyngrasp.sim.world import TIME_STEP, World

MONITOR_EVERY_STEPS = 8
#: Monitor checks in a row of a target held still that end a hold under ``hold_end``
#: "settled" (:data:`~dyngrasp.sim.judge.HOLD_SETTLED_S` of them).
HOLD_SETTLED_CHECKS = math.ceil(judge.HOLD_SETTLED_S / (MONITOR_EVERY_STEPS * TIME_STEP) - 1e-9)
SENSOR_STREAM = 7
"""The pose sensor's random stream is ``default_rng([task.seed, SENSOR_STREAM])``."""


@dataclass
class TrialLog:
    """What the simulation loop notes for the result: ``approach``, the arm's tracking
    error when the final approach was planned (:func:`approach_offset`; empty if never);
    ``knocked_s``, the simulated time (s) of the first knock-over; ``first_touch``, the
    first contact of the robot with the target while the gripper is open: its time
    ``t`` (s), the ``links`` touching, the ``status`` of the cycle whose trajectory the
    arm was executing, the ``latest`` cycle's status and the arm's joint ``speed``
    (rad/s, Euclidean norm)."""

    approach: dict = field(default_factory=dict)
    knocked_s: float | None = None
    first_touch: dict | None = None


def _percentile(x: list[float], q: float) -> float | None:
    return float(np.percentile(x, q)) if x else None


def _part_percentiles(cycles: list[dict[str, float]], q: float) -> dict[str, float] | None:
    """Per cycle part, the ``q``-th percentile (ms) over ``cycles``; None for no cycle."""
    if not cycles:
        return None
    return {k: round(float(np.percentile([c[k] for c in cycles], q)), 3) for k in cycles[0]}


#: The parts of a trial's wall time (``TrialResult.timing_s``): building the world, the
#: planning scene and the controller; the pose sensor; the controller's observe and cycle
#: calls; sampling the trajectory and commanding the arm and hand; moving the pad along
#: the conveyor; PyBullet's step; the judge's checks; closing everything; and the rest.
TIMING_PARTS = (
    "setup",
    "sensor",
    "controller",
    "commands",
    "conveyor",
    "physics",
    "judge",
    "teardown",
    "other",
)


class TrialObserver(Protocol):
    """Watches a trial's loop without changing it (a recording, the live window). A trial
    with observers loads its bodies' visual shapes, which they may read."""

    def start(self, world: World, controller: DynamicGraspController) -> None:
        """The world and controller are built; nothing has run yet."""

    def observe(self, t: float, pose: Pose | None) -> None:
        """The controller received the observation captured at ``t`` (s)."""

    def cycle(self, cmd: Command) -> None:
        """A controller cycle answered ``cmd``."""

    def after_step(self, world: World) -> None:
        """The world advanced one physics step."""


def run_trial(
    task: Task,
    options: TrialOptions | None = None,
    wall_limit_s: float | None = None,
    observers: Sequence[TrialObserver] = (),
    gui: bool = False,
) -> TrialResult:
    """Run one trial of ``task`` and judge it. ``wall_limit_s``: seconds of wall time
    (from the start, setup included) after which the trial stops with failure reason
    ``wall_limit`` (checked every :data:`MONITOR_EVERY_STEPS` physics steps); None: no
    limit. ``observers`` watch the loop; ``gui``: the world opens PyBullet's window
    (:class:`~dyngrasp.sim.world.World`)."""
    opts = options or TrialOptions()
    wall0 = time.perf_counter()
    deadline = None if wall_limit_s is None else wall0 + wall_limit_s
    parts = dict.fromkeys(TIMING_PARTS, 0.0)
    log = TrialLog()
    method = get_method(opts.method).on_base(opts.ablation_base)
    robot = get_robot(task.robot)
    world = World(
        task,
        robot,
        object_kind=opts.object_kind,
        gui=gui,
        slab_width_m=opts.slab_width_m,
        target_ride=opts.target_ride,
        solver_iterations=opts.solver_iterations,
        visuals=bool(gui or opts.video or observers),
    )
    scene = scene_for_task(task, robot, opts.slab_width_m, target_shape=opts.object_kind)
    recorder = None
    try:
        if opts.video:
            from dyngrasp.sim.video import VideoRecorder, camera_target

            recorder = VideoRecorder(opts.video, world.client, target=camera_target(task))
        ctrl = _controller(task, robot, method, opts, world, scene)
        for o in observers:
            o.start(world, ctrl)
        parts["setup"] = time.perf_counter() - wall0
        success, reason = _drive(world, ctrl, task, opts, recorder, parts, deadline, log, observers)
        rise_m = world.target_pose().position[2] - world.target_start.position[2]
    except BaseException:
        if recorder is not None:
            recorder.abort()
            recorder = None
        raise
    finally:
        t_close = time.perf_counter()
        if recorder is not None:
            recorder.close()
        release_scene(scene)
        world.close()
        parts["teardown"] = time.perf_counter() - t_close
    parts["physics"] = world.physics_s
    parts["conveyor"] = world.conveyor_s
    wall_s = time.perf_counter() - wall0
    parts["other"] = max(0.0, wall_s - sum(parts.values()))
    s = ctrl.stats
    return TrialResult(
        task=task.to_dict(),
        method=opts.method,
        success=success,
        grasp_time_s=s.grasp_time_s,
        sim_time_s=round(world.t, 6),
        num_grasp_switches=s.num_grasp_switches,
        num_ik_calls=s.num_ik_calls,
        num_replans=s.num_replans,
        failure_reason=reason,
        planner_ms_p50=_percentile(s.plan_ms, 50),
        planner_ms_p99=_percentile(s.plan_ms, 99),
        cycle_ms_p50=_percentile(s.cycle_ms, 50),
        cycle_ms_p99=_percentile(s.cycle_ms, 99),
        wall_s=round(wall_s, 3),
        cycle_ms_max=max(s.cycle_ms) if s.cycle_ms else None,
        cycle_part_ms_p99=_part_percentiles(s.cycle_parts_ms, 99),
        timing_s={k: round(v, 4) for k, v in parts.items()},
        approach_offset=log.approach or None,
        prediction_sources=_fractions(s.prediction_sources),
        object_rise_m=round(float(rise_m), 5),
        knocked_over_s=log.knocked_s,
        first_touch=log.first_touch,
        num_retreats=s.statuses.get(Status.RETREATING.value, 0),
    )


def _fractions(counts: dict[str, int]) -> dict[str, float] | None:
    """Each key's share of the counts (rounded to 4 digits), None for no count."""
    total = sum(counts.values())
    return {k: round(v / total, 4) for k, v in sorted(counts.items())} if total else None


def approach_offset(world: World, ctrl: DynamicGraspController, q: np.ndarray) -> dict:
    """Where the arm was, against the truth, when CANGRASP held and the final approach
    was planned (the arm's tracking error: the controller never sees the true pose).

    ``tcp_m``: the TCP's position (m) in the frame of the chosen grasp's pre-grasp at the
    *true* object pose (z along the approach, y the closing axis); ``angle_deg``: the
    angle between the TCP's and that pre-grasp's orientations; ``velocity_mps``: the
    conveyor's true velocity in the same frame; ``estimate_m``: the estimated (latest
    observed) minus the true object position, world frame."""
    true = world.target_pose()
    pre = true.matrix() @ ctrl.grasps.pregrasps[ctrl.current]
    tcp = fk(ctrl.robot, q)
    rel = invert_transform(pre) @ tcp
    velocity = pre[:3, :3].T @ world.motion.velocity(world.t)
    estimate = np.asarray(ctrl.predictor.predict(0.0).position) - np.asarray(true.position)
    return {
        "tcp_m": [round(float(v), 5) for v in rel[:3, 3]],
        "angle_deg": round(float(np.degrees(angle_between_rotations(tcp, pre))), 3),
        "velocity_mps": [round(float(v), 5) for v in velocity],
        "estimate_m": [round(float(v), 5) for v in estimate],
    }


def _controller(task: Task, robot, method: Method, opts: TrialOptions, world, scene):
    """The trial's controller: the arm as it moves under ``arm_limits``, the options'
    controller fields, then the method's overrides."""
    grasps = method.make_grasps(task.object, robot, opts.object_kind)
    name = predictor_name(task, method, opts)
    predictor = predictor_for_sensor(
        name,
        opts.perception().noise_m,
        truth=_oracle(world),
        kf_tuning=opts.kf_tuning,
        path=world.motion.position,
    )
    config = replace(ControllerConfig(), **opts.controller(), **dict(method.controller))
    return DynamicGraspController(
        robot.moving_at(opts.arm_limits),
        grasps,
        predictor,
        scene,
        task.object,
        world.target_model.bottom_z,
        config=config,
        clock=ComputeClock(opts.clock, opts.clock_scale),
        ranker=method.make_ranker(robot, task.object, opts.rm_merge, opts.motion_model),
        seed=task.seed,
    )


def predictor_name(task: Task, method: Method, opts: TrialOptions) -> str:
    """The predictor a trial of ``method`` on ``task`` runs: the method's own (nopred's
    none), else the conveyor's known path ("path") on a sinusoid under
    ``sinusoid_prediction`` truth, else the original's angle filter ("kf-angle") in
    place of ``kf`` on a circle under ``circular_prediction`` angle, else the trial's
    ``predictor``."""
    if method.predictor is not None:
        return method.predictor
    if task.scenario == "sinusoid" and opts.sinusoid_prediction == "truth":
        return "path"
    circular = task.scenario == "circular" and opts.circular_prediction == "angle"
    if circular and opts.predictor == "kf":
        return "kf-angle"
    return opts.predictor


def _oracle(world: World):
    """The true future pose (diagnosis only): the pad's path with the object's offset."""
    start = world.target_start
    pad0 = world.motion.position(0.0)
    offset = np.array(start.position) - pad0

    def fn(t: float) -> Pose:
        return Pose(tuple(world.motion.position(t) + offset), start.quat)

    return fn


def _drive(
    world: World,
    ctrl: DynamicGraspController,
    task: Task,
    opts,
    recorder,
    parts: dict[str, float],
    deadline: float | None = None,
    log: TrialLog | None = None,
    observers: Sequence[TrialObserver] = (),
):
    """The simulation loop; returns (success, failure_reason). The controller cycles once
    its last cycle's charged time has passed and, under ``cycle_on="observation"``, a pose
    frame newer than the one that cycle saw has arrived. Adds the wall time of the
    sensor, controller, command and judge parts to ``parts`` (s). ``deadline``: the
    ``time.perf_counter()`` value at which the trial stops as ``wall_limit``. ``log``
    receives what :class:`TrialLog` says (checked every :data:`MONITOR_EVERY_STEPS`
    steps); under ``knock_over`` "continue" the trial goes on after a knock-over: it
    fails as ``knocked_over`` at its end unless its final lift succeeds or another
    reason (a collision, the wall limit) stops it first; "fall" goes on likewise, but a
    target that falls :data:`~dyngrasp.sim.judge.FALLEN_M` while tracked ends the trial
    as ``knocked_over``. Under ``hold_end`` "settled" the hold ends, a success, once the
    target has been :func:`~dyngrasp.sim.judge.held_still` at every monitor check for
    :data:`~dyngrasp.sim.judge.HOLD_SETTLED_S`. The ``observers`` are told of each
    observation, command and step (their time counts in the part they are called from)."""
    clock = time.perf_counter
    sensor = PoseSensor(opts.perception(), np.random.default_rng([task.seed, SENSOR_STREAM]))
    busy_until = 0.0
    pending = None
    active = JointTrajectory.hold(world.robot.home)
    sent: tuple[JointTrajectory | None, int] = (None, 0)
    close_at = done_at = None
    was_lifted = False
    go_on = opts.knock_over in ("continue", "fall")
    rest = judge.rest_height(world) if opts.knock_over == "fall" else None
    # hold_end "settled": the monitor checks in a row that found the target held still
    settling = opts.hold_end == "settled"
    still, hold_from = 0, np.inf
    log = TrialLog() if log is None else log
    executing = latest = None
    # the stamps of the newest pose frame delivered and of the one the last cycle saw
    newest = seen = None
    fresh_only = opts.cycle_on == "observation"
    limit = world.motion.duration
    try:
        while True:
            t = world.t
            t0 = clock()
            if sensor.due(t):
                sensor.capture(t, world.target_pose())
            delivered = sensor.deliver(t)
            t1 = clock()
            parts["sensor"] += t1 - t0
            for stamp, pose in delivered:
                newest = stamp
                ctrl.observe(stamp, pose)
                for o in observers:
                    o.observe(stamp, pose)
            if (
                pending is None
                and done_at is None
                and t >= busy_until - 1e-9
                and not (fresh_only and newest == seen)
            ):
                seen = newest
                q, qd = world.arm_state()
                cmd = ctrl.cycle(ArmState(t, q, qd))
                latest = cmd.status
                for o in observers:
                    o.cycle(cmd)
                if cmd.status is Status.APPROACHING:
                    log.approach.update(approach_offset(world, ctrl, q))
                if cmd.compute_s > 0 or cmd.trajectory is not None:
                    pending = (t + cmd.compute_s, cmd)
                    busy_until = t + cmd.compute_s
                else:
                    busy_until = sensor.next_arrival_s()
            t2 = clock()
            parts["controller"] += t2 - t1
            if pending is not None and t >= pending[0] - 1e-9:
                cmd = pending[1]
                pending = None
                if cmd.trajectory is not None:
                    active = cmd.trajectory
                    executing = cmd.status
                if cmd.close_at is not None:
                    close_at, done_at = cmd.close_at, cmd.done_at
                    hold_from = active.end_time
            if close_at is not None and t >= close_at and not world.gripper_closed:
                world.command_gripper(close=True)
            # a trajectory's resting end commands the same targets step after step, which
            # the motors keep: they are sent once
            end = active.resting_end(t + TIME_STEP)
            if not end or active is not sent[0] or end != sent[1]:
                world.command_arm(*active.sample(t + TIME_STEP))
            sent = (active, end)
            parts["commands"] += clock() - t2
            world.step()
            t3 = clock()
            if recorder is not None:
                recorder.maybe_capture(world.t)
            for o in observers:
                o.after_step(world)
            if world.step_count % MONITOR_EVERY_STEPS == 0:
                if deadline is not None and clock() > deadline:
                    return False, "wall_limit"
                if log.first_touch is None and not world.gripper_closed:
                    links = world.links_touching(world.target)
                    if links:
                        log.first_touch = {
                            "t": round(world.t, 6),
                            "links": links,
                            "status": None if executing is None else executing.value,
                            "latest": None if latest is None else latest.value,
                            "speed": round(float(np.linalg.norm(world.arm_state()[1])), 3),
                        }
                reason = judge.monitor(world, target_in_hand=world.gripper_closed)
                if reason == "knocked_over":
                    if log.knocked_s is None:
                        log.knocked_s = round(world.t, 6)
                    if go_on:
                        reason = None
                if reason is None and rest is not None and done_at is None:
                    if judge.fallen(world, rest):
                        if log.knocked_s is None:
                            log.knocked_s = round(world.t, 6)
                        reason = "knocked_over"
                if reason is not None:
                    return False, reason
                if world.gripper_closed and judge.lifted(world):
                    was_lifted = True
                if settling and done_at is not None and world.t >= hold_from:
                    still = still + 1 if judge.held_still(world, done_at) else 0
            if done_at is not None and (world.t >= done_at or still >= HOLD_SETTLED_CHECKS):
                verdict = judge.judge_hold(world, was_lifted)
                if not verdict.success and log.knocked_s is not None:
                    return False, "knocked_over"
                return verdict.success, verdict.failure_reason
            if done_at is None and world.t >= limit:
                if log.knocked_s is not None:
                    return False, "knocked_over"
                reached = any(Status(k).found_grasp for k in ctrl.stats.statuses)
                return False, "timeout" if reached else "unreachable"
            parts["judge"] += clock() - t3
    except p.error:
        return False, "physics_error"


def write_result(path: str | Path, result: TrialResult) -> None:
    """Write the result JSON atomically."""
    import json

    from dyngrasp.files import atomic_write_text

    atomic_write_text(Path(path), json.dumps(result.to_dict(), indent=2) + "\n")
