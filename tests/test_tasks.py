"""Task validation and task files."""

from __future__ import annotations

import json
import math
import os
from dataclasses import replace

import pytest

from dyngrasp.errors import DyngraspError
from dyngrasp.motions import TASK_FIELDS, Obstacle, Task, read_tasks, sample_tasks, write_tasks


def task_dict(**kw) -> dict:
    d = dict(
        robot="mico",
        scenario="linear",
        object="cube",
        speed_mps=0.03,
        theta_deg=90.0,
        distance_m=0.3,
        length_m=1.0,
        direction=-1,
        z_start_m=0.01,
        z_end_m=0.01,
        object_yaw_rad=1.0,
        obstacles=[],
        slab=False,
        seed=5,
    )
    d.update(kw)
    return d


def test_fields_match_design():
    assert TASK_FIELDS == (
        "robot",
        "scenario",
        "object",
        "speed_mps",
        "theta_deg",
        "distance_m",
        "length_m",
        "direction",
        "z_start_m",
        "z_end_m",
        "object_yaw_rad",
        "obstacles",
        "slab",
        "seed",
    )
    task = Task.from_dict(task_dict())
    assert list(task.to_dict()) == list(TASK_FIELDS)
    assert task.theta_rad == pytest.approx(math.pi / 2)


def test_round_trip_dict_and_json():
    tasks = []
    for scenario in ("linear", "obstacles", "slab", "zmotion", "varyspeed", "circular"):
        tasks += sample_tasks("ur5", scenario, ["mustard_bottle", "cube"], 2, 1)
    for task in tasks:
        assert Task.from_dict(task.to_dict()) == task
        assert Task.from_dict(json.loads(task.to_json())) == task
    obstacle_task = next(t for t in tasks if t.obstacles)
    assert isinstance(obstacle_task.obstacles[0], Obstacle)
    assert json.loads(obstacle_task.to_json())["obstacles"][0].keys() == {"object", "pose"}


def test_file_round_trip(tmp_path):
    tasks = sample_tasks("mico", "obstacles", ["cube", "sugar_box"], 3, 2)
    path = tmp_path / "tasks.jsonl"
    write_tasks(path, tasks)
    lines = path.read_text().splitlines()
    assert len(lines) == len(tasks)
    for line, task in zip(lines, tasks, strict=True):
        assert json.loads(line)["theta_deg"] == task.theta_deg
    assert read_tasks(path) == tasks
    path.write_text("\n" + path.read_text() + "\n\n")
    assert read_tasks(path) == tasks
    write_tasks(tmp_path / "empty.jsonl", [])
    assert read_tasks(tmp_path / "empty.jsonl") == []


def test_int_and_float_coercion():
    task = Task.from_dict(task_dict(length_m=1, distance_m=1, theta_deg=0))
    assert isinstance(task.length_m, float) and isinstance(task.theta_deg, float)
    assert Task.from_dict(task.to_dict()) == task


@pytest.mark.parametrize(
    "change,pattern",
    [
        (dict(robot="kuka"), r"'robot' has unknown value 'kuka'.*ur5"),
        (dict(scenario="spiral"), r"'scenario' has unknown value 'spiral'.*linear"),
        (dict(object="banana"), r"'object' has unknown value 'banana'.*mustard_bottle"),
        (dict(speed_mps=0.0), r"'speed_mps' must be in \["),
        (dict(speed_mps=-0.01), r"'speed_mps' must be in \["),
        (dict(speed_mps="fast"), r"'speed_mps' must be a number"),
        (dict(speed_mps=True), r"'speed_mps' must be a number"),
        (dict(speed_mps=float("nan")), r"'speed_mps' must be a finite number"),
        (dict(distance_m=float("inf")), r"'distance_m' must be a finite number"),
        (dict(length_m=0), r"'length_m' must be in \["),
        (dict(distance_m=-0.2), r"'distance_m' must be in \["),
        (dict(theta_deg=360.0), r"'theta_deg' must be in \[0, 360\)"),
        (dict(theta_deg=-1.0), r"'theta_deg' must be in \[0, 360\)"),
        (dict(direction=0), r"'direction' must be \+1"),
        (dict(direction=2), r"'direction' must be \+1"),
        (dict(direction=1.0), r"'direction' must be an integer"),
        (dict(scenario="zmotion", z_start_m=0.0), r"'z_start_m' must be in \[0.01, 1.0\]"),
        (dict(scenario="zmotion", z_end_m=1.5), r"'z_end_m' must be in \[0.01, 1.0\]"),
        (dict(z_start_m=0.2), r"'z_start_m' must be 0.01 .*only zmotion"),
        (dict(object_yaw_rad=None), r"'object_yaw_rad' must be a number"),
        (dict(slab=1), r"'slab' must be true or false"),
        (dict(slab=True), r"'slab' must be false for scenario 'linear'"),
        (dict(scenario="slab"), r"'slab' must be true for scenario 'slab'"),
        (dict(scenario="obstacles"), r"'obstacles' is empty but scenario 'obstacles'"),
        (dict(obstacles="none"), r"'obstacles' must be a list"),
        (dict(obstacles=[{"object": "cube"}]), r"obstacles\[0\].*missing field\(s\) pose"),
        (
            dict(obstacles=[{"object": "cube", "pose": [0, 0, 0.025, 0, 0, 0, 1], "x": 1}]),
            r"obstacles\[0\].*unknown field\(s\) x",
        ),
        (
            dict(obstacles=[{"object": "rock", "pose": [0, 0, 0, 0, 0, 0, 1]}]),
            r"obstacles\[0\].*'object' has unknown value 'rock'",
        ),
        (
            dict(obstacles=[{"object": "cube", "pose": [0, 0, 0]}]),
            r"obstacles\[0\].*'pose' must be 7 numbers",
        ),
        (
            dict(obstacles=[{"object": "cube", "pose": [0, 0, 0, 0, 0, 0, 2]}]),
            r"obstacles\[0\].*unit quaternion",
        ),
        (dict(seed=-1), r"'seed' must be in \[0, 2\*\*63\)"),
        (dict(seed=2**63), r"'seed' must be in \[0, 2\*\*63\)"),
        (dict(seed=1.5), r"'seed' must be an integer"),
    ],
)
def test_validation_errors(change, pattern):
    with pytest.raises(DyngraspError, match=pattern) as info:
        Task.from_dict(task_dict(**change))
    assert "\n" not in str(info.value)


def test_missing_and_extra_fields():
    d = task_dict()
    del d["seed"], d["slab"]
    with pytest.raises(DyngraspError, match=r"missing field\(s\) slab, seed: add them"):
        Task.from_dict(d)
    with pytest.raises(DyngraspError, match=r"unknown field\(s\) theta_rad: remove them"):
        Task.from_dict(task_dict(theta_rad=1.0))
    with pytest.raises(DyngraspError, match="must be a JSON object"):
        Task.from_dict([1, 2, 3])


def test_dataclass_is_frozen_and_validated_on_replace():
    task = Task.from_dict(task_dict())
    with pytest.raises(AttributeError):
        task.speed_mps = 1.0
    with pytest.raises(DyngraspError, match="direction"):
        replace(task, direction=3)


@pytest.mark.parametrize(
    "bad_line,pattern",
    [
        ("{not json", r"not valid JSON"),
        ("[1, 2]", r"must be a JSON object"),
        (json.dumps(task_dict(speed_mps=-1)), r"'speed_mps' must be in \["),
        (json.dumps(task_dict(extra=1)), r"unknown field\(s\) extra"),
        (json.dumps(task_dict()).replace("0.03", "NaN"), r"finite number"),
    ],
)
def test_malformed_lines_name_file_and_line(tmp_path, bad_line, pattern):
    good = json.dumps(task_dict())
    path = tmp_path / "bad.jsonl"
    path.write_text(f"{good}\n\n{bad_line}\n{good}\n")
    with pytest.raises(DyngraspError, match=rf"bad\.jsonl:3: .*{pattern}") as info:
        read_tasks(path)
    assert "\n" not in str(info.value)


def test_read_missing_file(tmp_path):
    with pytest.raises(DyngraspError, match="does not exist"):
        read_tasks(tmp_path / "nope.jsonl")
    (tmp_path / "bin.jsonl").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(DyngraspError, match="not UTF-8"):
        read_tasks(tmp_path / "bin.jsonl")


def test_write_failures_leave_nothing_half_written(tmp_path):
    tasks = sample_tasks("ur5", "linear", ["cube"], 3, 0)
    with pytest.raises(DyngraspError, match="cannot write task file"):
        write_tasks(tmp_path / "no_dir" / "t.jsonl", tasks)
    target = tmp_path / "t.jsonl"
    write_tasks(target, tasks[:1])
    before = target.read_text()
    with pytest.raises(DyngraspError, match="not a Task"):
        write_tasks(target, [*tasks, {"robot": "ur5"}])
    assert target.read_text() == before
    if os.name == "posix" and os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        try:
            with pytest.raises(DyngraspError, match="cannot write task file"):
                write_tasks(locked / "t.jsonl", tasks)
            assert list(locked.iterdir()) == []
        finally:
            locked.chmod(0o700)
    (tmp_path / "adir").mkdir()
    with pytest.raises(DyngraspError, match="cannot write task file"):
        write_tasks(tmp_path / "adir", tasks)
    assert {p.name for p in tmp_path.iterdir()} <= {"adir", "locked", "t.jsonl"}


def test_slab_tasks_start_clear_of_the_robot_at_home():
    from dyngrasp.motions import slab_pose
    from dyngrasp.planning.scene import PlanningScene
    from dyngrasp.robots import get_robot

    for robot in ("ur5", "mico"):
        spec = get_robot(robot)
        for task in sample_tasks(robot, "slab", ["cube"], 15, 0):
            scene = PlanningScene(spec)
            scene.add_box(*slab_pose(task))
            assert scene.free(spec.home)[0], task
            scene.close()
