"""Fixtures shared by several test modules. Every test runs with its own user data
directory (``DYNGRASP_DATA``), so no test reads or writes the registrations and artifacts
of the user running it."""

from __future__ import annotations

import pytest

from dyngrasp.motions import sample_task
from dyngrasp.options import TrialOptions


@pytest.fixture(autouse=True, scope="session")
def _user_data_directory(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("DYNGRASP_DATA", str(tmp_path_factory.mktemp("user-data")))
    yield
    mp.undo()


@pytest.fixture
def bare_robot(tmp_path, monkeypatch) -> str:
    """A robot of the user's, ``arm`` (the UR5's simulated URDF), registered in a fresh user
    data directory with no artifact built: what ``run`` and ``bench`` must refuse."""
    from dyngrasp.robots import builtin_robot_names, get_robot, write_urdf
    from dyngrasp.robots.user import RobotChoices, add_robot

    monkeypatch.setenv("DYNGRASP_DATA", str(tmp_path / "bare-robot-data"))
    ur5 = get_robot("ur5")
    urdf = write_urdf("ur5", tmp_path / "arm.urdf")
    choices = RobotChoices(
        ur5.arm_joints, ur5.gripper_joints, ur5.tcp_link, ur5.backoff_m, home=tuple(ur5.home)
    )
    add_robot("arm", urdf, choices, builtin_robot_names())
    return "arm"


@pytest.fixture(scope="session")
def recorded(tmp_path_factory):
    """One short trial (the default of ``dyngrasp run``: a UR5, method rm, the mustard
    bottle on the linear conveyor, task 0) run with a recorder: (task, options, result
    row, recording file)."""
    from dyngrasp.pipeline.trial import run_trial
    from dyngrasp.sim.recording import TrialRecorder, save_recording

    task = sample_task("ur5", "linear", "mustard_bottle", 0, 0)
    opts = TrialOptions(method="rm")
    recorder = TrialRecorder()
    result = run_trial(task, opts, observers=[recorder]).to_dict()
    path = tmp_path_factory.mktemp("recording") / "trial.dgrec.npz"
    save_recording(path, recorder.recording(task.to_dict(), "rm", {}, result))
    return task, opts, result, path
