"""Conveyor motions, scenarios, sampling, obstacle layout, slab and plots."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from dyngrasp.errors import DyngraspError
from dyngrasp.motions import (
    BASE_KEEPOUT_RADIUS_M,
    ConveyorMotion,
    Task,
    get_scenario,
    plot_tasks,
    sample_task,
    sample_tasks,
    scenario_names,
    slab_pose,
)
from dyngrasp.motions.layout import (
    PAD_HALF_DIAGONAL_M,
    distance_to_path,
    obstacle_regions,
    path_coordinates,
    region_of,
)
from dyngrasp.motions.scenarios import varyspeed_start_speed
from dyngrasp.objects import OBSTACLE_NAMES, get_object, object_names


def make_task(scenario="linear", **kw) -> Task:
    fields = dict(
        robot="ur5",
        scenario=scenario,
        object="mustard_bottle",
        speed_mps=0.05,
        theta_deg=37.0,
        distance_m=0.5,
        length_m=1.0,
        direction=1,
        z_start_m=0.01,
        z_end_m=0.01,
        object_yaw_rad=0.3,
        obstacles=(),
        slab=scenario == "slab",
        seed=7,
    )
    fields.update(kw)
    return Task(**fields)


def path_length(motion: ConveyorMotion, n: int = 20001, horizontal: bool = True) -> float:
    p = motion.position(np.linspace(0.0, motion.duration, n))
    if horizontal:
        p = p[:, :2]
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def interior_times(motion: ConveyorMotion, n: int = 101) -> np.ndarray:
    return np.linspace(0.01, 0.99, n) * motion.duration


CONSTANT_SPEED = ["linear", "obstacles", "slab", "circular"]


def test_scenarios_listed_in_paper_order():
    assert scenario_names() == [
        "linear",
        "obstacles",
        "slab",
        "zmotion",
        "varyspeed",
        "circular",
        "sinusoid",
    ]
    with pytest.raises(DyngraspError, match="unknown scenario 'spiral'.*linear"):
        get_scenario("spiral")


@pytest.mark.parametrize(
    "robot,speeds",
    [
        ("mico", [0.03, 0.03, 0.02, 0.03, 0.03, 0.02, 0.01]),
        ("ur5", [0.05, 0.05, 0.03, 0.05, 0.05, 0.03, 0.01]),
    ],
)
def test_paper_speeds(robot, speeds):
    got = [get_scenario(s).speed_mps(robot) for s in scenario_names()]
    assert got == pytest.approx(speeds)
    assert get_scenario("linear").speed_mps(robot, 2.0) == pytest.approx(2 * speeds[0])
    with pytest.raises(DyngraspError, match="speed scale"):
        get_scenario("linear").speed_mps(robot, 0.0)


def test_varyspeed_start_speeds_match_paper():
    assert varyspeed_start_speed(0.03) == pytest.approx(0.01)
    assert varyspeed_start_speed(0.05) == pytest.approx(0.03)
    # below 3 cm/s the floor v1 / 3 keeps the pad moving forward
    assert varyspeed_start_speed(0.015) == pytest.approx(0.005)


@pytest.mark.parametrize("direction", [1, -1])
@pytest.mark.parametrize("theta", [0.0, 37.0, 200.0, 359.0])
def test_linear_closed_form(theta, direction):
    task = make_task(theta_deg=theta, direction=direction)
    m = ConveyorMotion(task)
    assert m.duration == pytest.approx(task.length_m / task.speed_mps)
    assert path_length(m) == pytest.approx(task.length_m, rel=1e-9)
    half = math.atan(task.length_m / (2 * task.distance_m))
    start_angle = math.atan2(m.start()[1], m.start()[0])
    end_angle = math.atan2(m.end()[1], m.end()[0])
    th = task.theta_rad
    expected_start, expected_end = th - direction * half, th + direction * half
    assert math.remainder(start_angle - expected_start, 2 * math.pi) == pytest.approx(0, abs=1e-12)
    assert math.remainder(end_angle - expected_end, 2 * math.pi) == pytest.approx(0, abs=1e-12)
    mid = m.position(0.5 * m.duration)
    assert mid[:2] == pytest.approx(task.distance_m * np.array([math.cos(th), math.sin(th)]))
    # the chord is perpendicular to the ray through its midpoint
    chord = m.end() - m.start()
    assert np.dot(chord[:2], mid[:2]) == pytest.approx(0, abs=1e-12)


@pytest.mark.parametrize("scenario", CONSTANT_SPEED)
@pytest.mark.parametrize("direction", [1, -1])
def test_constant_speed_and_direction(scenario, direction):
    if scenario == "obstacles":
        task = replace(sample_tasks("ur5", "obstacles", ["cube"], 1, 0)[0], direction=direction)
    else:
        task = make_task(scenario, direction=direction, theta_deg=123.0)
    m = ConveyorMotion(task)
    t = interior_times(m)
    v = m.velocity(t)
    assert np.linalg.norm(v, axis=-1) == pytest.approx(task.speed_mps, rel=1e-12)
    p = m.position(t)
    cross_z = p[:, 0] * v[:, 1] - p[:, 1] * v[:, 0]
    assert np.all(np.sign(cross_z) == direction)


@pytest.mark.parametrize("direction", [1, -1])
def test_circular_closed_form(direction):
    task = make_task("circular", speed_mps=0.03, theta_deg=300.0, direction=direction)
    m = ConveyorMotion(task)
    t = np.linspace(0.0, m.duration, 1001)
    p = m.position(t)
    assert np.hypot(p[:, 0], p[:, 1]) == pytest.approx(task.distance_m, rel=1e-12)
    assert path_length(m) == pytest.approx(task.length_m, rel=1e-6)
    assert math.atan2(p[0, 1], p[0, 0]) == pytest.approx(
        math.remainder(task.theta_rad, 2 * math.pi)
    )
    swept = np.unwrap(np.arctan2(p[:, 1], p[:, 0]))
    assert swept[-1] - swept[0] == pytest.approx(direction * task.length_m / task.distance_m)


@pytest.mark.parametrize("scenario", scenario_names())
@pytest.mark.parametrize("direction", [1, -1])
def test_velocity_is_derivative_of_position(scenario, direction):
    task = sample_tasks("mico", scenario, ["sugar_box"], 1, 3)[0]
    task = replace(task, direction=direction)
    m = ConveyorMotion(task)
    t = interior_times(m, 57)
    h = 1e-3
    numeric = (m.position(t + h) - m.position(t - h)) / (2 * h)
    assert m.velocity(t) == pytest.approx(numeric, rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("scenario", scenario_names())
def test_clamped_at_the_ends_and_vectorised(scenario):
    task = sample_tasks("ur5", scenario, ["cube"], 1, 5)[0]
    m = ConveyorMotion(task)
    assert m.position(-5.0) == pytest.approx(m.start())
    assert m.position(m.duration + 10.0) == pytest.approx(m.end())
    assert np.all(m.velocity(np.array([-1.0, m.duration + 1.0])) == 0.0)
    t = np.linspace(0, m.duration, 12).reshape(3, 4)
    assert m.position(t).shape == (3, 4, 3)
    assert m.velocity(t).shape == (3, 4, 3)
    assert m.position(2.0).shape == (3,)
    for k in np.ndindex(3, 4):
        assert m.position(t[k]) == pytest.approx(m.position(t)[k])
    assert m.progress(m.duration) == pytest.approx(task.length_m)


@pytest.mark.parametrize("robot,v0,v1", [("mico", 0.01, 0.03), ("ur5", 0.03, 0.05)])
def test_varyspeed_accelerates_linearly_and_covers_l(robot, v0, v1):
    task = sample_tasks(robot, "varyspeed", ["cube"], 1, 0)[0]
    m = ConveyorMotion(task)
    assert m.duration == pytest.approx(2 * task.length_m / (v0 + v1))
    t = np.linspace(0.0, m.duration, 101)
    speed = np.linalg.norm(m.velocity(t), axis=-1)
    assert speed[0] == pytest.approx(v0)
    assert speed[-1] == pytest.approx(v1)
    assert speed == pytest.approx(v0 + (v1 - v0) * t / m.duration)
    assert path_length(m) == pytest.approx(task.length_m, rel=1e-9)
    assert m.progress(m.duration) == pytest.approx(task.length_m)


def test_zmotion_heights():
    task = make_task("zmotion", z_start_m=0.05, z_end_m=0.35, direction=-1)
    m = ConveyorMotion(task)
    assert m.start()[2] == pytest.approx(0.05)
    assert m.end()[2] == pytest.approx(0.35)
    assert m.position(0.5 * m.duration)[2] == pytest.approx(0.2)
    v = m.velocity(interior_times(m))
    assert np.linalg.norm(v[:, :2], axis=-1) == pytest.approx(task.speed_mps)
    assert v[:, 2] == pytest.approx(0.30 / m.duration)
    # horizontal projection is the linear chord
    flat = ConveyorMotion(make_task("linear", direction=-1))
    assert m.position(interior_times(m))[:, :2] == pytest.approx(
        flat.position(interior_times(flat))[:, :2]
    )


@pytest.mark.parametrize("scenario", ["linear", "circular", "sinusoid", "varyspeed"])
def test_pad_on_floor_outside_zmotion(scenario):
    task = sample_tasks("ur5", scenario, ["cube"], 1, 2)[0]
    m = ConveyorMotion(task)
    z = m.position(np.linspace(0, m.duration, 50))[:, 2]
    assert np.all(z == pytest.approx(0.01))


def test_sinusoid_shape_and_time_reversal():
    plus = make_task("sinusoid", speed_mps=0.01, theta_deg=75.0, direction=1)
    minus = replace(plus, direction=-1)
    mp, mm = ConveyorMotion(plus), ConveyorMotion(minus)
    assert mp.duration == pytest.approx(mm.duration)
    assert mp.duration == pytest.approx(plus.length_m / plus.speed_mps)
    t = np.linspace(0.0, mp.duration, 301)
    p_plus = mp.position(t)
    p_minus = mm.position(mp.duration - t)
    assert p_minus == pytest.approx(p_plus, abs=1e-12)
    assert mm.velocity(mp.duration - t) == pytest.approx(-mp.velocity(t), abs=1e-12)

    # amplitude l/8 and period l/3 about the chord, both ends on the chord
    c, o = path_coordinates(plus.theta_rad, plus.distance_m, p_plus[:, :2])
    assert np.abs(o).max() == pytest.approx(plus.length_m / 8, rel=1e-3)
    assert o == pytest.approx(
        plus.length_m / 8 * np.sin(2 * np.pi * (c + 0.5) / (plus.length_m / 3)), abs=1e-12
    )
    assert o[0] == pytest.approx(0, abs=1e-12) and o[-1] == pytest.approx(0, abs=1e-12)
    # the chord coordinate advances at speed_mps
    c_rate = np.diff(c) / np.diff(t)
    assert c_rate == pytest.approx(plus.speed_mps)

    # not the original's path for d = -1, mirrored about the ray through the base
    th = plus.theta_rad
    axis = np.array([math.cos(th), math.sin(th)])
    reflect = 2 * np.outer(axis, axis) - np.eye(2)
    mirrored = p_plus[:, :2] @ reflect.T
    assert np.abs(mm.position(t)[:, :2] - mirrored).max() > 0.1
    c_m, o_m = path_coordinates(th, plus.distance_m, mm.position(t)[:, :2])
    assert not np.allclose(o_m, o[::-1] * -1)


def test_sinusoid_moves_counter_clockwise_overall():
    for d in (1, -1):
        m = ConveyorMotion(make_task("sinusoid", speed_mps=0.01, direction=d))
        p = m.position(np.linspace(0, m.duration, 2001))
        swept = np.unwrap(np.arctan2(p[:, 1], p[:, 0]))
        assert np.sign(swept[-1] - swept[0]) == d


def test_sampling_deterministic_and_prefix_stable():
    objects = ["mustard_bottle", "cube", "power_drill"]
    a = sample_tasks("ur5", "obstacles", objects, 5, 11)
    b = sample_tasks("ur5", "obstacles", objects, 5, 11)
    assert a == b
    assert len(a) == 15
    short = sample_tasks("ur5", "obstacles", objects, 2, 11)
    assert short == a[: len(short)]
    # task k for an object does not depend on the other objects or on n
    alone = sample_tasks("ur5", "obstacles", ["cube"], 5, 11)
    assert alone == [t for t in a if t.object == "cube"]
    assert sample_task("ur5", "obstacles", "cube", 3, 11) == alone[3]
    # a different seed changes the tasks; seeds differ between tasks
    assert sample_tasks("ur5", "obstacles", objects, 5, 12) != a
    assert len({t.seed for t in a}) == len(a)


def test_sampling_speed_scale_only_changes_speed():
    base = sample_tasks("mico", "circular", ["cube"], 4, 0)
    fast = sample_tasks("mico", "circular", ["cube"], 4, 0, speed_scale=1.5)
    for b, f in zip(base, fast, strict=True):
        assert f.speed_mps == pytest.approx(1.5 * b.speed_mps)
        assert replace(f, speed_mps=b.speed_mps) == b
    slow = sample_tasks("mico", "varyspeed", ["cube"], 1, 0, speed_scale=0.5)[0]
    assert ConveyorMotion(slow).start_speed_mps == pytest.approx(0.015 / 3)


@pytest.mark.parametrize("robot,r_range", [("mico", (0.15, 0.4)), ("ur5", (0.3, 0.7))])
@pytest.mark.parametrize("scenario", scenario_names())
def test_sampled_parameters_in_paper_ranges(robot, r_range, scenario):
    tasks = sample_tasks(robot, scenario, ["cube", "sugar_box"], 25, 4)
    spec = get_scenario(scenario)
    for t in tasks:
        assert r_range[0] <= t.distance_m <= r_range[1]
        assert 0 <= t.theta_deg < 360
        assert t.length_m == 1.0
        assert t.speed_mps == pytest.approx(spec.speed_mps(robot))
        assert 0 <= t.object_yaw_rad < 2 * math.pi
        assert t.slab == (scenario == "slab")
        assert bool(t.obstacles) == (scenario == "obstacles")
        if scenario == "zmotion":
            assert 0.01 <= t.z_start_m <= 0.4 and 0.01 <= t.z_end_m <= 0.4
        else:
            assert t.z_start_m == t.z_end_m == 0.01
    assert {t.direction for t in tasks} == {1, -1}


def test_sampling_bad_inputs():
    with pytest.raises(DyngraspError, match="unknown robot 'kuka'"):
        sample_tasks("kuka", "linear", ["cube"], 1, 0)
    with pytest.raises(DyngraspError, match="unknown scenario"):
        sample_tasks("ur5", "loop", ["cube"], 1, 0)
    with pytest.raises(DyngraspError, match="unknown object 'banana'"):
        sample_tasks("ur5", "linear", ["banana"], 1, 0)
    with pytest.raises(DyngraspError, match="seed"):
        sample_tasks("ur5", "linear", ["cube"], 1, -1)
    with pytest.raises(DyngraspError, match="n must be"):
        sample_tasks("ur5", "linear", ["cube"], -2, 0)
    with pytest.raises(DyngraspError, match="speed scale"):
        sample_tasks("ur5", "linear", ["cube"], 1, 0, speed_scale=float("nan"))
    assert sample_tasks("panda", "linear", ["cube"], 1, 0)[0].robot == "panda"


def test_obstacle_regions_layout():
    regions = obstacle_regions()
    assert len(regions) == 5
    assert [r.side for r in regions] == [1, 1, 1, -1, -1]
    for r in regions:
        assert r.c_range[1] - r.c_range[0] == pytest.approx(0.3)
        assert r.offset_range == (0.15, 0.25)
    far = sorted(r.c_range for r in regions if r.side == 1)
    assert far[0][0] == pytest.approx(-0.5) and far[-1][1] == pytest.approx(0.5)
    assert far[1][0] - far[0][1] == pytest.approx(0.05)
    assert far[2][0] - far[1][1] == pytest.approx(0.05)


@pytest.mark.parametrize("robot", ["mico", "ur5"])
def test_obstacles_placed_by_the_rule(robot):
    tasks = sample_tasks(robot, "obstacles", object_names(), 15, 9)
    used_regions = set()
    for task in tasks:
        assert [o.object for o in task.obstacles] == list(OBSTACLE_NAMES)
        regions = [region_of(task, np.array(o.position[:2])) for o in task.obstacles]
        assert None not in regions
        assert len(set(regions)) == 3
        used_regions.update(regions)
        clearance = max(PAD_HALF_DIAGONAL_M, get_object(task.object).footprint_radius)
        placed = []
        for o in task.obstacles:
            spec = get_object(o.object)
            xy = np.array(o.position[:2])
            c, off = path_coordinates(task.theta_rad, task.distance_m, xy)
            assert 0.15 <= abs(off) <= 0.25
            assert o.position[2] == pytest.approx(spec.height / 2)
            qx, qy, qz, qw = o.quat
            assert qx == qy == 0.0 and qw >= 0
            assert math.hypot(*xy) >= BASE_KEEPOUT_RADIUS_M + spec.footprint_radius
            dist = distance_to_path(task.theta_rad, task.distance_m, task.length_m, xy)
            assert dist >= clearance + spec.footprint_radius
            for q, rq in placed:
                assert np.hypot(*(xy - q)) >= rq + spec.footprint_radius
            placed.append((xy, spec.footprint_radius))
    assert used_regions == {0, 1, 2, 3, 4}


def test_slab_pose_over_linear_path():
    task = make_task("slab", speed_mps=0.03, theta_deg=30.0)
    centre, quat, size = slab_pose(task)
    assert size == pytest.approx((1.0, 0.10, 0.02))
    th = task.theta_rad
    assert centre[:2] == pytest.approx((0.5 * math.cos(th), 0.5 * math.sin(th)))
    # bottom face 0.40 m above the pad top (pad centre 0.01, 0.02 thick)
    assert centre[2] - size[2] / 2 == pytest.approx(0.02 + 0.40)
    # the slab's x axis runs along the path
    m = ConveyorMotion(task)
    along = (m.end() - m.start())[:2]
    yaw = 2 * math.atan2(quat[2], quat[3])
    assert abs(np.dot([math.cos(yaw), math.sin(yaw)], along / np.linalg.norm(along))) == (
        pytest.approx(1.0)
    )
    with pytest.raises(DyngraspError, match="no straight path"):
        slab_pose(make_task("circular"))


def test_plot_writes_png(tmp_path):
    tasks = (
        sample_tasks("ur5", "obstacles", ["cube"], 2, 0)
        + sample_tasks("ur5", "slab", ["cube"], 1, 0)
        + sample_tasks("ur5", "circular", ["cube"], 1, 0)
        + sample_tasks("ur5", "sinusoid", ["cube"], 1, 0)
    )
    out = tmp_path / "tasks.png"
    plot_tasks(tasks, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    many = tmp_path / "many.png"
    plot_tasks(sample_tasks("mico", "linear", ["cube"], 40, 0), many)
    assert many.stat().st_size > 1000
    with pytest.raises(DyngraspError, match="cannot write plot"):
        plot_tasks(tasks, tmp_path / "missing" / "x.png")
    assert set(tmp_path.iterdir()) == {many, out}
