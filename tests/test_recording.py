"""Trial recordings: what they hold, that recording changes no result, where the shapes
sit, and the file's refusals (foreign, damaged, newer, pickled)."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import quat_to_matrix
from dyngrasp.motions import sample_task
from dyngrasp.pipeline.result import TIMING_FIELDS
from dyngrasp.robots import fk, get_robot
from dyngrasp.sim.recording import (
    ARRAYS,
    FORMAT,
    RECORD_RATE_HZ,
    VERSION,
    Recording,
    TrialRecorder,
    load_recording,
    save_recording,
)


def _untimed(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in TIMING_FIELDS}


def test_recording_does_not_change_the_trial_result(recorded):
    from dyngrasp.pipeline.trial import run_trial

    task, opts, with_recording, _ = recorded
    without = run_trial(task, opts).to_dict()
    assert _untimed(with_recording) == _untimed(without)


def test_a_recording_holds_the_scene_the_frames_and_every_cycle(recorded):
    task, _, result, path = recorded
    rec = load_recording(path)
    h = rec.header
    assert (h["format"], h["version"], h["task"], h["result"]) == (
        FORMAT,
        VERSION,
        task.to_dict(),
        result,
    )
    assert {link["body"] for link in h["links"]} == {"arm", "pad", "target"}
    names = {link["name"] for link in h["links"] if link["body"] == "arm"}
    assert {"left_finger", "right_finger"} <= names
    # frames at the fixed rate over the whole trial
    t = rec["frame_t"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(result["sim_time_s"], abs=1 / RECORD_RATE_HZ)
    assert np.all(np.diff(t) < 1 / RECORD_RATE_HZ + 1 / 240 + 1e-9)
    # the recorded TCP link follows the recorded joints (the arm's FK)
    robot = get_robot("ur5")
    arm_q = rec["frame_q"].astype(float)
    assert np.isfinite(arm_q).all() and not np.allclose(arm_q[0], arm_q[-1])
    # observations at 5 Hz, every cycle with its status; the last starts the approach
    assert np.allclose(np.diff(rec["obs_t"]), 0.2)
    statuses = [rec.status(c) for c in range(rec.num_cycles)]
    assert statuses[-1] == "approaching" and "tracking" in statuses
    last = rec.num_cycles - 1
    assert rec["cycle_close_at"][last] == pytest.approx(result["grasp_time_s"] + 1.0, abs=0.5)
    assert rec["cycle_can_grasp"][last] and not rec["cycle_can_grasp"][0]
    assert h["score_names"] == ["motion_aware", "reachability"]
    for c, status in enumerate(statuses):
        rows = rec.ranked(c)
        if status == "tracking":
            ranked = rec["ranked_index"][rows]
            assert len(ranked) == 10 and rec["cycle_chosen"][c] in ranked
            assert np.isfinite(rec["ranked_scores"][rows]).any(axis=1).all()
            assert np.isfinite(rec["cycle_predicted"][c]).all()
            assert np.isfinite(rec["cycle_pregrasp"][c]).all()
        # a cycle that commands a motion records its trajectory, whose TCP path is the FK
        # of its joints
        traj = rec.trajectory(c)
        assert (traj.stop > traj.start) == (status in ("tracking", "approaching")), status
        q = rec["traj_q"][traj].astype(float)
        np.testing.assert_allclose(fk(robot, q)[:, :3, 3], rec["traj_tcp"][traj], atol=1e-5)
    assert result["success"] == (h["result"]["failure_reason"] is None)


def test_the_file_round_trips_every_array(recorded, tmp_path):
    rec = load_recording(recorded[3])
    again = load_recording(save_recording(tmp_path / "copy.dgrec.npz", rec))
    assert again.header == rec.header
    assert set(again.arrays) == set(ARRAYS)
    for k, v in rec.arrays.items():
        np.testing.assert_array_equal(again[k], v, err_msg=k)
        assert again[k].dtype == np.dtype(ARRAYS[k][1]), k


@pytest.mark.parametrize("robot", ["ur5", "mico"])
def test_every_shape_sits_where_pybullet_has_its_link(robot):
    """Each link's recorded shapes, placed by its recorded frame, lie within PyBullet's
    bounding box of that link (a frame off by a link's inertial offset would not)."""
    from dyngrasp.bullet import pybullet as p
    from dyngrasp.sim.world import World

    task = sample_task(robot, "slab", "mustard_bottle", 0, 0)
    world = World(task, get_robot(robot), "primitive")
    try:
        world.command_arm(world.robot.home + 0.3, np.zeros(world.robot.dof))
        world.step(60)
        recorder = TrialRecorder()
        recorder.start(world, None)
        rec = recorder.recording({}, "simple", {}, {})
        poses = rec["frame_poses"][-1].astype(float)
        checked = 0
        for k, link in enumerate(rec.header["links"]):
            shapes = [m for m, s in enumerate(rec.header["shapes"]) if s["link"] == k]
            if not shapes:
                continue
            v = np.concatenate([rec.shape(m)[0] for m in shapes]).astype(float)
            world_v = v @ quat_to_matrix(poses[k, 3:]).T + poses[k, :3]
            body = {"arm": world.arm, "pad": world.pad, "target": world.target}.get(
                link["body"], world.slab
            )
            lo, hi = (np.array(x) for x in p.getAABB(body, link["link"], world.client))
            assert np.all(world_v.min(axis=0) >= lo - 1e-3), link
            assert np.all(world_v.max(axis=0) <= hi + 1e-3), link
            checked += 1
        assert checked == len({s["link"] for s in rec.header["shapes"]}) >= 10
    finally:
        world.close()


# ---------------------------------------------------------------------------- refusals
def _rewrite(src, dst, header=None, drop=(), extra=None):
    """A copy of recording ``src`` at ``dst`` with its header replaced, members dropped
    and ``extra`` members added (written as NumPy writes them)."""
    with np.load(src, allow_pickle=False) as z:
        members = {k: z[k] for k in z.files if k not in drop}
    if header is not None:
        members["header"] = np.frombuffer(json.dumps(header).encode(), np.uint8)
    members.update(extra or {})
    with open(dst, "wb") as fh:
        np.savez(fh, **members)
    return dst


def _header(path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return json.loads(z["header"].tobytes())


def _case(name: str, src, d):
    if name == "missing":
        return d / "none.dgrec.npz", "no such recording"
    if name == "directory":
        return d, "not a file"
    if name == "text":
        (d / "t.txt").write_text("hello\n")
        return d / "t.txt", "not a dyngrasp trial recording"
    if name == "foreign_npz":
        with open(d / "f.npz", "wb") as fh:
            np.savez(fh, x=np.arange(3))
        return d / "f.npz", "not a dyngrasp trial recording"
    if name == "foreign_header":
        return _rewrite(src, d / "h.npz", header={"format": "other", "version": 1}), "not a dyngr"
    if name == "newer":
        h = {**_header(src), "version": VERSION + 1}
        return _rewrite(src, d / "n.npz", header=h), "newer than this dyngrasp reads"
    if name == "missing_array":
        return _rewrite(src, d / "m.npz", drop=("traj_q",)), "damaged trial recording"
    if name == "inconsistent":
        short = {"cycle_t": np.zeros(1)}
        return _rewrite(src, d / "i.npz", extra=short), "damaged trial recording"
    if name == "pickled":
        objs = {"frame_t": np.array([{"a": 1}], dtype=object)}
        return _rewrite(src, d / "p.npz", extra=objs), "not a readable trial recording"
    if name == "truncated":
        data = src.read_bytes()
        (d / "cut.npz").write_bytes(data[: len(data) // 2])
        return d / "cut.npz", "not a readable trial recording"
    raise AssertionError(name)


REFUSALS = [
    "missing",
    "directory",
    "text",
    "foreign_npz",
    "foreign_header",
    "newer",
    "missing_array",
    "inconsistent",
    "pickled",
    "truncated",
]


@pytest.mark.parametrize("name", REFUSALS)
def test_a_bad_recording_is_one_line_naming_the_problem_and_the_fix(
    name, recorded, tmp_path, capsys
):
    from dyngrasp.cli import main

    path, expected = _case(name, recorded[3], tmp_path)
    before = path.read_bytes() if path.is_file() else None
    with pytest.raises(DyngraspError, match=expected):
        load_recording(path)
    assert main(["view", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("dyngrasp: error: ") and expected in err[0]
    assert "Traceback" not in err[0]
    if before is not None:
        assert path.read_bytes() == before


def test_a_recording_is_an_npz_with_a_json_header_and_no_pickle(recorded):
    path = recorded[3]
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
    assert names == {f"{k}.npy" for k in ("header", *ARRAYS)}
    with np.load(path, allow_pickle=False) as z:  # would raise on any object array
        assert all(z[k].dtype != object for k in z.files)
    assert isinstance(load_recording(path), Recording)
