import json
from dataclasses import replace

import numpy as np
import pytest

from dyngrasp.cli import main
from dyngrasp.motions import sample_tasks, write_tasks
from dyngrasp.pipeline.result import TIMING_FIELDS
from dyngrasp.pipeline.trial import TrialOptions, run_trial
from dyngrasp.robots import get_robot

FAST = TrialOptions(method="simple", object_kind="primitive")


def _strip(d: dict) -> dict:
    return {k: v for k, v in d.items() if k not in TIMING_FIELDS}


def test_ur5_grasps_a_moving_cube_and_lifts_it():
    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    r = run_trial(task, FAST)
    assert r.success, r.failure_reason
    assert r.failure_reason is None
    assert 0 < r.grasp_time_s < r.sim_time_s
    assert r.num_ik_calls > 0 and r.num_replans > 0


def test_same_task_same_result():
    task = sample_tasks("ur5", "linear", ["cube"], 2, 0)[1]
    a = run_trial(task, FAST).to_dict()
    b = run_trial(task, FAST).to_dict()
    assert _strip(a) == _strip(b)


def test_the_timing_parts_account_for_the_trial_wall_time():
    from dyngrasp.pipeline.trial import TIMING_PARTS

    r = run_trial(sample_tasks("ur5", "linear", ["cube"], 1, 0)[0], FAST)
    assert tuple(r.timing_s) == TIMING_PARTS
    assert all(v >= 0 for v in r.timing_s.values())
    assert sum(r.timing_s.values()) == pytest.approx(r.wall_s, abs=0.01)
    assert r.timing_s["physics"] > 0 and r.timing_s["setup"] > 0 and r.timing_s["controller"] > 0


def test_without_prediction_the_hand_closes_where_the_object_was():
    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    blind = run_trial(
        task, TrialOptions(method="simple", object_kind="primitive", predictor="none")
    )
    kf = run_trial(task, FAST)
    # both reach the final approach; only the predicted one closes on the moving cube
    assert blind.grasp_time_s is not None and kf.grasp_time_s is not None
    assert (blind.success, blind.failure_reason) == (False, "missed")
    assert kf.success
    # the original's verdict reads the target's rise: the lifted cube rose, the missed one
    # stayed on the flat path
    assert kf.object_rise_m >= 0.03 and abs(blind.object_rise_m) < 0.01


def test_run_from_a_task_file_prints_the_result_contract(tmp_path, capsys):
    tasks = sample_tasks("ur5", "linear", ["cube"], 2, 0)
    f = tmp_path / "t.jsonl"
    write_tasks(f, tasks)
    code = main(
        [
            "run",
            "--task-file",
            str(f),
            "--task-index",
            "0",
            "--objects",
            "primitive",
            "--method",
            "simple",
            "--json",
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    for key in [
        "robot",
        "scenario",
        "object",
        "speed_mps",
        "theta_deg",
        "distance_m",
        "seed",
        "method",
        "success",
        "grasp_time_s",
        "sim_time_s",
        "num_grasp_switches",
        "num_ik_calls",
        "num_replans",
        "failure_reason",
        "planner_ms_p50",
        "planner_ms_p99",
        "wall_s",
        "version",
    ]:
        assert key in out
    assert out["seed"] == tasks[0].seed


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", "--robot", "kuka"], "unknown robot 'kuka'"),
        (["run", "--object", "banana"], "unknown object 'banana'"),
        (["run", "--scenario", "spiral"], "unknown scenario 'spiral'"),
        (["run", "--method", "magic"], "unknown value 'magic': choose one of rm, reach"),
        (["run", "--predictor", "crystal-ball"], "crystal-ball"),
        (["run", "--video", "/nonexistent/dir/v.mp4"], "does not exist"),
        (
            [
                "tasks",
                "--robot",
                "ur5",
                "--scenario",
                "linear",
                "--object",
                "cube",
                "--n",
                "0",
                "--out",
                "x.jsonl",
            ],
            "positive integer",
        ),
        (["robot", "info", "--robot", "r2d2"], "unknown robot 'r2d2'"),
    ],
)
def test_bad_input_gets_one_line_and_exit_2(argv, message, capsys):
    assert _exit_code(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1


def test_malformed_task_file_names_the_line(tmp_path, capsys):
    f = tmp_path / "bad.jsonl"
    tasks = sample_tasks("ur5", "linear", ["cube"], 1, 0)
    write_tasks(f, tasks)
    f.write_text(f.read_text() + '{"robot": "ur5"}\n')
    assert main(["run", "--task-file", str(f), "--task-index", "1"]) == 2
    err = capsys.readouterr().err
    assert "bad.jsonl:2" in err and len(err.strip().splitlines()) == 1


def _exit_code(argv: list[str]) -> int:
    """main's return code, or the code of the SystemExit argparse raises."""
    try:
        return main(argv)
    except SystemExit as e:
        return int(e.code)


@pytest.mark.parametrize("method", ["reach", "baseline"])
def test_database_methods_grasp_moving_objects(method):
    tasks = sample_tasks("ur5", "linear", ["mustard_bottle"], 6, 0)
    results = [run_trial(t, TrialOptions(method=method)) for t in tasks]  # mesh: as the databases
    assert all(r.method == method for r in results)
    # Table I: both methods succeed on about 0.9 of linear trials.
    assert sum(r.success for r in results) >= 4, [r.failure_reason for r in results]


def test_lstm_predictor_drives_a_trial():
    task = sample_tasks("ur5", "circular", ["cube"], 1, 0)[0]
    r = run_trial(task, replace(FAST, predictor="lstm"))
    # the network's predictions reach a final approach and a verdict on it
    assert r.num_replans > 0 and r.grasp_time_s is not None
    assert r.failure_reason not in ("unreachable", "timeout", "physics_error")


def test_prediction_sources_of_a_kalman_trial():
    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    assert run_trial(task, FAST).prediction_sources == {"kf": 1.0}


def test_a_sinusoid_under_the_truth_is_predicted_from_the_path():
    task = sample_tasks("ur5", "sinusoid", ["cube"], 1, 0)[0]
    r = run_trial(task, replace(FAST, sinusoid_prediction="truth"))
    assert r.prediction_sources == {"path": 1.0}
    assert r.grasp_time_s is not None


def test_the_row_says_where_the_arm_was_against_the_truth_at_cangrasp():
    """CANGRASP held on the estimate: against the true object pose the TCP is within
    1.1 b of the true grasp, give or take the estimate's error; the conveyor's velocity
    is the task's speed in the pre-grasp frame."""
    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    r = run_trial(task, FAST)
    assert r.success
    a = r.approach_offset
    assert set(a) == {"tcp_m", "angle_deg", "velocity_mps", "estimate_m"}
    b = get_robot("ur5").backoff_m
    to_grasp = np.linalg.norm(np.array(a["tcp_m"]) - [0.0, 0.0, b])
    assert to_grasp <= 1.1 * b + np.linalg.norm(a["estimate_m"]) + 1e-3
    assert 0.0 <= a["angle_deg"] <= 20.0 + 1.0
    assert np.linalg.norm(a["velocity_mps"]) == pytest.approx(task.speed_mps, rel=1e-3)


def _blocked_task():
    """A UR5 linear task with a soup can standing on the path 2 cm ahead of the pad:
    the conveyor runs the cube into it within the first second."""
    from dyngrasp.motions import Task
    from dyngrasp.motions.paths import ConveyorMotion

    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    motion = ConveyorMotion(task)
    ahead = motion.position(0.0) + 0.11 * motion.velocity(0.0) / task.speed_mps
    can = {"object": "tomato_soup_can", "pose": [ahead[0], ahead[1], 0.051, 0, 0, 0, 1]}
    return Task.from_dict({**task.to_dict(), "scenario": "obstacles", "obstacles": [can]})


def test_a_knock_over_ends_the_trial_or_under_continue_lets_it_go_on():
    task = _blocked_task()
    stop = run_trial(task, FAST)
    assert (stop.success, stop.failure_reason) == (False, "knocked_over")
    assert stop.knocked_over_s is not None and stop.knocked_over_s == stop.sim_time_s
    go_on = run_trial(task, replace(FAST, knock_over="continue"))
    assert go_on.knocked_over_s == stop.knocked_over_s
    assert go_on.sim_time_s > stop.sim_time_s
    # it went on: a success, or knocked over at the end, or stopped later by another
    # reason (here the arm meets the can the cube pushed off its place)
    assert go_on.success or go_on.failure_reason in ("knocked_over", "collision")
    assert run_trial(sample_tasks("ur5", "linear", ["cube"], 1, 0)[0], FAST).knocked_over_s is None


class _TargetIntoTheHand:
    """A test observer that, at simulated time ``at_s``, puts the target into the palm
    (6 cm behind the TCP)."""

    def __init__(self, at_s: float) -> None:
        self.at_s = at_s
        self.done = False

    def start(self, world, controller) -> None:
        pass

    def observe(self, t, pose) -> None:
        pass

    def cycle(self, cmd) -> None:
        pass

    def after_step(self, world) -> None:
        from dyngrasp.bullet import pybullet as p

        if not self.done and world.t >= self.at_s:
            tcp = world.tcp_pose().matrix()
            palm = tcp[:3, 3] - 0.06 * tcp[:3, 2]
            quat = world.target_pose().quat
            p.resetBasePositionAndOrientation(
                world.target, palm.tolist(), list(quat), physicsClientId=world.client
            )
            self.done = True


def test_the_first_touch_of_the_open_hand_is_recorded():
    """A target put into the palm of the open hand at 0.5 s is touched at once: the
    result says when, by which links, while the arm executed which cycle's trajectory;
    a trial whose hand touches only when it closes records none."""
    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    r = run_trial(task, FAST, observers=[_TargetIntoTheHand(0.5)])
    touch = r.first_touch
    assert touch is not None and 0.5 <= touch["t"] <= 0.5 + 9 / 240
    assert touch["links"] == ["gripper_body"]  # the palm
    assert touch["status"] in (None, "tracking") and touch["speed"] >= 0.0
    clean = run_trial(task, FAST)
    assert clean.success and clean.first_touch is None


class _TargetKnockedDown(_TargetIntoTheHand):
    """A test observer that, at simulated time ``at_s``, lays the target on its side
    beside the pad, its centre ``drop_m`` lower than where it rode."""

    def __init__(self, at_s: float, drop_m: float) -> None:
        super().__init__(at_s)
        self.drop_m = drop_m

    def after_step(self, world) -> None:
        from dyngrasp.bullet import pybullet as p

        if not self.done and world.t >= self.at_s:
            x, y, z = world.position(world.target)
            side = p.getQuaternionFromEuler([np.pi / 2, 0.0, 0.0])
            p.resetBasePositionAndOrientation(
                world.target, [x, y, z - self.drop_m], side, physicsClientId=world.client
            )
            self.done = True


@pytest.mark.parametrize(("drop_m", "ends"), [(0.05, True), (0.01, False)])
def test_under_fall_a_tracked_target_that_falls_3_cm_ends_the_trial(drop_m, ends):
    """``knock_over`` "fall" (the original's test): a knock-over alone lets the trial go
    on, as under "continue"; the target's centre 3 cm below where it rode, while the arm
    tracks, ends it as knocked over."""
    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    opts = replace(FAST, knock_over="fall")
    fall = run_trial(task, opts, observers=[_TargetKnockedDown(0.5, drop_m)])
    assert fall.knocked_over_s is not None and fall.knocked_over_s <= 0.5 + 9 / 240
    if ends:
        assert (fall.success, fall.failure_reason) == (False, "knocked_over")
        assert fall.sim_time_s == pytest.approx(fall.knocked_over_s, abs=1e-6)
    else:
        assert fall.sim_time_s > 1.0  # tipped, not fallen: it went on
    assert run_trial(task, replace(FAST, knock_over="fall")).success


class _Events:
    """Records the order of pose frames ("frame") and controller cycles ("cycle")."""

    def __init__(self) -> None:
        self.events: list[str] = []

    def start(self, world, controller) -> None:
        pass

    def observe(self, t, pose) -> None:
        self.events.append("frame")

    def cycle(self, cmd) -> None:
        self.events.append("cycle")

    def after_step(self, world) -> None:
        pass


@pytest.mark.parametrize("clock", ["budget", "measured"])
def test_cycling_on_observations_starts_no_cycle_without_a_new_frame(clock):
    """Under ``cycle_on="observation"`` a pose frame arrives between any two cycles (and
    before the first), whichever clock charges the cycles; the trial still grasps."""
    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    seen = _Events()
    opts = replace(FAST, method="rm", clock=clock, cycle_on="observation")
    r = run_trial(task, opts, observers=[seen])
    assert r.success, r.failure_reason
    runs = "".join("c" if e == "cycle" else "f" for e in seen.events)
    assert runs.count("c") > 3 and "cc" not in runs and runs[0] == "f"


def test_a_settled_hold_ends_early_with_the_full_holds_verdict():
    from dyngrasp.motions.sampling import sample_task

    task = sample_task("ur5", "linear", "bleach_cleanser", 0, 0)
    full = run_trial(task, TrialOptions(method="rm", hold_end="full"))
    settled = run_trial(task, TrialOptions(method="rm", hold_end="settled"))
    assert full.success and settled.success
    assert settled.grasp_time_s == full.grasp_time_s
    # the hold is 2 s; held still from its start, the settled one ends after about 0.27 s
    assert full.sim_time_s - 2.0 < settled.sim_time_s < full.sim_time_s - 1.5


def test_a_target_creeping_in_the_fingers_is_held_all_the_hold():
    # the primitive cube slides in this grasp at 2-5 mm/s through the hold
    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    full = run_trial(task, replace(FAST, hold_end="full"))
    settled = run_trial(task, replace(FAST, hold_end="settled"))
    assert _strip(settled.to_dict()) == _strip(full.to_dict())
