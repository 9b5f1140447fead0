"""``dyngrasp robot add``: a URDF checked against dyngrasp's conventions and registered in the
user data directory, so every command takes ``--robot NAME``; the malformed URDFs it
refuses (one line on stderr naming the problem and the fix, exit 2, nothing written, the
input unchanged); and ``robot remove``."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import numpy as np
import pytest

from dyngrasp.cli import main
from dyngrasp.geometry import matrix_to_rpy, rpy_to_matrix
from dyngrasp.motions import get_scenario
from dyngrasp.robots import get_robot, robot_names, write_urdf
from dyngrasp.robots.registry import panda_urdf_path
from dyngrasp.robots.user import robots_dir, user_robot_names
from dyngrasp.robots.validate import check_robot

UR5_CHOICES = [
    "--arm-joints",
    "shoulder_pan_joint,shoulder_lift_joint,elbow_joint,wrist_1_joint,wrist_2_joint,wrist_3_joint",
    "--gripper-joints",
    "left_finger_joint",
    "right_finger_joint",
    "--tcp-link",
    "tcp",
    "--home",
    *"0 -1.15 0.9 -0.66 0 0".split(),
]
PANDA_CHOICES = [
    "--arm-joints",
    *(f"panda_joint{i}" for i in range(1, 8)),
    "--gripper-joints",
    "panda_finger_joint1,panda_finger_joint2",
    "--tcp-link",
    "panda_grasptarget",
    "--home",
    *"0 -0.7853981633974483 0 -2.356194490192345 0 1.5707963267948966 0.7853981633974483".split(),
    "--max-acceleration",
    "15,7.5,10,12.5,15,20,20",
    "--gripper-force-n",
    "70",
    "--backoff-m",
    "0.075",
]


@pytest.fixture
def data(tmp_path, monkeypatch) -> Path:
    """A fresh user data directory."""
    d = tmp_path / "data"
    monkeypatch.setenv("DYNGRASP_DATA", str(d))
    return d


@pytest.fixture(scope="module")
def ur5_urdf(tmp_path_factory) -> Path:
    return write_urdf("ur5", tmp_path_factory.mktemp("urdf") / "ur5.urdf")


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def _snapshot(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_builtin_robots_follow_the_conventions():
    """The check is the convention: dyngrasp's own robots pass it."""
    for name in ("ur5", "mico", "panda"):
        spec = get_robot(name)
        checked = check_robot(
            spec.urdf_path, spec.arm_joints, spec.gripper_joints, spec.tcp_link, spec.backoff_m
        )
        assert checked.base_link == spec.base_link


def test_a_registered_robot_is_a_robot_every_command_takes(data, ur5_urdf, tmp_path, capsys):
    before = ur5_urdf.read_bytes()
    assert main(["robot", "add", "arm", "--urdf", str(ur5_urdf), *UR5_CHOICES, "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert ur5_urdf.read_bytes() == before
    assert record["tasks_as"] == "ur5" and record["source"]["urdf"] == str(ur5_urdf)
    assert record["collision_model"]["fitted"] is False  # boxes and cylinders already
    assert "arm" in robot_names() and user_robot_names() == ["arm"]
    spec, ur5 = get_robot("arm"), get_robot("ur5")
    assert spec.name == "arm" and spec.arm_joints == ur5.arm_joints
    np.testing.assert_allclose(spec.lower, ur5.lower)
    np.testing.assert_allclose(spec.home, ur5.home)
    assert main(["robot", "info", "--robot", "arm", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["tcp_link"] == "tcp"
    # A task of the new robot takes the UR5's conveyor parameters.
    out = tmp_path / "tasks.jsonl"
    argv = ["tasks", "--robot", "arm", "--scenario", "linear", "--object", "cube", "--n", "2"]
    assert main([*argv, "--out", str(out)]) == 0
    capsys.readouterr()
    ur5_range = get_scenario("linear").distance_range_m("ur5")
    for line in out.read_text().splitlines():
        assert ur5_range[0] <= json.loads(line)["distance_m"] <= ur5_range[1]
    # Trials need its artifacts: refused with the command that builds them.
    assert main(["run", "--robot", "arm", "--object", "cube", "--method", "rm"]) == 2
    err = _one_line(capsys)
    assert "arm lacks" in err and "`dyngrasp build all --robot arm --object cube`" in err
    bench = ["bench", "--robot", "arm", "--method", "rm", "--object", "cube", "--trials", "1"]
    assert main([*bench, "--db", str(tmp_path / "r.sqlite")]) == 2
    err = _one_line(capsys)
    assert "arm lacks" in err and "`dyngrasp build all --robot arm --object cube`" in err
    assert not (tmp_path / "r.sqlite").exists()
    assert main(["robot", "remove", "arm"]) == 0
    assert "arm" not in robot_names() and not (robots_dir() / "arm").exists()


def test_the_panda_through_robot_add_is_dyngrasps_panda(data, capsys):
    argv = ["robot", "add", "franka", "--urdf", str(panda_urdf_path()), *PANDA_CHOICES]
    assert main([*argv, "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["collision_model"]["fitted"] is True
    assert record["collision_model"]["primitives"]["panda_leftfinger"] == ["box"]
    franka, panda = get_robot("franka"), get_robot("panda")
    assert franka.urdf_path.read_text() == panda.urdf_path.read_text()
    for attr in ("lower", "upper", "max_velocity", "max_acceleration", "home", "gripper_open"):
        np.testing.assert_allclose(getattr(franka, attr), getattr(panda, attr), atol=1e-12)
    assert (franka.gripper_force_n, franka.backoff_m) == (panda.gripper_force_n, panda.backoff_m)
    assert (franka.stroke_m, franka.finger_depth_m) == (panda.stroke_m, panda.finger_depth_m)


def _edit(text: str, pattern: str, repl: str, count: int = 1) -> str:
    out, n = re.subn(pattern, repl, text, count=count, flags=re.S)
    assert n, pattern
    return out


def _joint(text: str, name: str, old: str, new: str) -> str:
    i = text.index(f'<joint name="{name}"')
    j = text.index("</joint>", i)
    assert old in text[i:j]
    return text[:i] + text[i:j].replace(old, new) + text[j:]


def _link(text: str, name: str, pattern: str, repl: str, count: int = 1) -> str:
    i = text.index(f'<link name="{name}"')
    j = text.index("</link>", i)
    return text[:i] + _edit(text[i:j], pattern, repl, count) + text[j:]


#: (case, how the UR5's URDF is changed (or an extra file), extra flags, expected in the error)
BAD_URDFS = [
    ("not_xml", lambda t: t[: len(t) // 2], [], "not valid XML (line"),
    ("not_a_robot", lambda t: '<sdf version="1.6"><model name="x"/></sdf>', [], "not <robot>"),
    (
        "unknown_joint",
        lambda t: t.replace('"elbow_joint"', '"elbow"'),
        [],
        "has no joint 'elbow_joint': its moving joints are",
    ),
    (
        "no_limits",
        lambda t: _joint(t, "elbow_joint", 'lower="-3.14159265359" upper="3.14159265359" ', ""),
        [],
        "arm joint 'elbow_joint' has no position limits: add lower= and upper=",
    ),
    (
        "no_velocity",
        lambda t: _joint(t, "elbow_joint", 'velocity="3.15"', ""),
        [],
        "arm joint 'elbow_joint' has no velocity limit",
    ),
    (
        "revolute_finger",
        lambda t: _joint(t, "left_finger_joint", 'type="prismatic"', 'type="revolute"'),
        [],
        "finger joint 'left_finger_joint' is revolute",
    ),
    (
        "closing_along_x",
        lambda t: _joint(t, "tcp_joint", 'rpy="0 0 0"', 'rpy="0 0 1.5707963267949"'),
        [],
        'not its y axis (the closing axis): turn the TCP frame by rpy="0.0000 0.0000 -1.5708"',
    ),
    (
        "approach_backwards",
        lambda t: _joint(t, "tcp_joint", 'rpy="0 0 0"', 'rpy="3.14159265358979 0 0"'),
        [],
        "does not point from the palm 'gripper_body' towards the fingertips",
    ),
    (
        "tcp_off_centre",
        lambda t: _joint(t, "tcp_joint", 'xyz="0 0 0.15"', 'xyz="0 0.03 0.15"'),
        [],
        "is 3.0 cm off the fingers' centre line",
    ),
    (
        "finger_without_collision",
        lambda t: _link(t, "left_finger", r"<collision>.*?</collision>", "", count=0),
        [],
        "finger link 'left_finger' has no <collision>",
    ),
    (
        "missing_mesh",
        lambda t: _link(
            t,
            "wrist_1_link",
            r"<collision>(.*?)<geometry>.*?</geometry>",
            r'<collision>\1<geometry><mesh filename="meshes/gone.obj"/></geometry>',
        ),
        [],
        "collision mesh 'meshes/gone.obj' not found",
    ),
    (
        "damaged_mesh",
        lambda t: _link(
            t,
            "wrist_1_link",
            r"<collision>(.*?)<geometry>.*?</geometry>",
            r'<collision>\1<geometry><mesh filename="nan.obj"/></geometry>',
        ),
        [],
        "some vertices are not finite numbers",
    ),
    (
        "mesh_format",
        lambda t: _link(
            t,
            "wrist_1_link",
            r"<collision>(.*?)<geometry>.*?</geometry>",
            r'<collision>\1<geometry><mesh filename="part.dae"/></geometry>',
        ),
        [],
        "format .dae is not read: give an OBJ or STL file",
    ),
    ("out_of_order", lambda t: t, ["order"], "--arm-joints out of chain order"),
    ("one_finger", lambda t: t, ["one_finger"], "give their two prismatic joints"),
    ("home_outside", lambda t: t, ["home_outside"], "outside its limits"),
    ("home_count", lambda t: t, ["home_count"], "--home has 5 values but the arm has 6 joints"),
    ("home_below_floor", lambda t: t, ["no_home"], "the TCP 0.005 m below the floor"),
    ("bad_name", lambda t: t, ["bad_name"], "robot name 'My Arm' is not allowed"),
    ("builtin_name", lambda t: t, ["builtin_name"], "'panda' is one of dyngrasp's own robots"),
]


def _flags(change: list[str]) -> tuple[str, list[str]]:
    """The robot name and the choices of a case."""
    flags = list(UR5_CHOICES)
    name = "arm"
    if "order" in change:
        first, second, *rest = flags[1].split(",")
        flags[1] = ",".join([second, first, *rest])
    if "one_finger" in change:
        flags[3:5] = ["left_finger_joint"]
    home = flags.index("--home")
    if "home_outside" in change:
        flags[home + 3] = "9"
    if "home_count" in change:
        del flags[home + 1]
    if "no_home" in change:
        del flags[home : home + 7]
    if "bad_name" in change:
        name = "My Arm"
    if "builtin_name" in change:
        name = "panda"
    return name, flags


@pytest.mark.parametrize("case,edit,change,expected", BAD_URDFS, ids=[c[0] for c in BAD_URDFS])
def test_a_malformed_urdf_gets_one_line_and_nothing_is_written(
    case, edit, change, expected, data, ur5_urdf, tmp_path, capsys
):
    urdf = tmp_path / "in" / "robot.urdf"
    urdf.parent.mkdir()
    urdf.write_text(edit(ur5_urdf.read_text()))
    (urdf.parent / "nan.obj").write_text("v 0 0 nan\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n")
    (urdf.parent / "part.dae").write_text("<COLLADA/>")
    inputs = _snapshot(urdf.parent)
    name, flags = _flags(change)
    assert main(["robot", "add", name, "--urdf", str(urdf), *flags]) == 2
    err = _one_line(capsys)
    assert err.startswith("dyngrasp: error: ") and expected in err, err
    assert _snapshot(urdf.parent) == inputs
    assert not data.exists() or not any(data.rglob("*.json"))


@pytest.mark.parametrize(
    "rpy", ["0 0 1.5707963267949", "3.14159265358979 0 0", "1.5707963267949 0 0.4"]
)
def test_the_rpy_an_axis_error_gives_turns_the_tcp_right(rpy, data, ur5_urdf, tmp_path, capsys):
    """Turning the TCP frame as the error says makes the URDF pass."""
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(_joint(ur5_urdf.read_text(), "tcp_joint", 'rpy="0 0 0"', f'rpy="{rpy}"'))
    argv = ["robot", "add", "arm", "--urdf", str(urdf), *UR5_CHOICES]
    assert main(argv) == 2
    fix = re.search(r'rpy="([^"]+)"', _one_line(capsys)).group(1)
    turned = rpy_to_matrix(np.array(rpy.split(), float)) @ rpy_to_matrix(
        np.array(fix.split(), float)
    )
    new = " ".join(f"{v:.12g}" for v in matrix_to_rpy(turned))
    urdf.write_text(_joint(ur5_urdf.read_text(), "tcp_joint", 'rpy="0 0 0"', f'rpy="{new}"'))
    assert main(argv) == 0


def test_a_name_is_registered_once(data, ur5_urdf, capsys):
    argv = ["robot", "add", "arm", "--urdf", str(ur5_urdf), *UR5_CHOICES]
    assert main(argv) == 0
    capsys.readouterr()
    registered = _snapshot(data)
    assert main(argv) == 2
    assert "you have a robot named 'arm' already" in _one_line(capsys)
    assert _snapshot(data) == registered
    assert main(["robot", "remove", "nobody"]) == 2
    assert "no robot 'nobody' of yours" in _one_line(capsys)
