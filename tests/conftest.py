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
