"""``dyngrasp build all``: its steps in dependency order, which artifacts it keeps, and its
one progress view's estimate of the time left (on a clock the test turns)."""

from __future__ import annotations

import io
import json

import pytest

from dyngrasp.build_all import (
    BuildView,
    Step,
    artifact_level,
    estimate,
    plan_steps,
    serves,
)
from dyngrasp.cli import main
from dyngrasp.files import user_artifact_dir
from dyngrasp.objects.registry import object_names


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_steps_come_in_dependency_order():
    steps = plan_steps("ur5", ["cube", "bracket"])
    assert [s.name for s in steps] == [
        "grasps ur5/cube",
        "grasps ur5/bracket",
        "reachability ur5",
        "motion-aware ur5/cube",
        "motion-aware ur5/bracket",
    ]


def test_a_full_artifact_serves_a_quick_request_not_the_reverse():
    assert serves("full", quick=True) and serves("full", quick=False)
    assert serves("quick", quick=True) and not serves("quick", quick=False)
    assert not serves(None, quick=True)


@pytest.mark.parametrize("robot", ["ur5", "mico", "panda"])
def test_the_shipped_artifacts_are_found_full(robot):
    for step in plan_steps(robot, object_names()):
        level, where = artifact_level(step)
        assert level == "full", where


def test_a_new_robot_has_no_artifact(bare_robot):
    assert artifact_level(Step("grasps", bare_robot, "cube"))[0] is None


def test_the_estimate_counts_every_bar_unit():
    total, units = estimate(Step("grasps", "ur5", "cube"), quick=True)
    assert set(units) == {"grasp", "trial"} and total > 0
    quick, _ = estimate(Step("motion-aware", "ur5", "cube"), quick=True)
    full, _ = estimate(Step("motion-aware", "ur5", "cube"), quick=False)
    assert full > 10 * quick


def test_the_view_estimates_the_time_left_from_the_rate_it_sees():
    clock, out = Clock(), io.StringIO()
    view = BuildView([100.0, 100.0], out, clock=clock, names=["a", "b"])
    assert view.seconds_left() is None
    view.begin(0, {"trial": 1.0}, 0.0)
    bar = view.bar("stage 1", 100, 0, "trial")
    clock.t = 25.0
    bar.update(50)  # half of step a's estimate in 25 s: twice as fast as estimated
    assert view.fraction() == pytest.approx(0.25)
    assert view.seconds_left() == pytest.approx(150 * 0.5)
    bar.update(50)
    bar.close()
    view.end(0, "built")
    view.begin(1, {"trial": 1.0}, 0.0)
    # Work found done in checkpoints counts as done, not as speed.
    resumed = view.bar("stage 1", 100, 80, "trial")
    assert view.fraction() == pytest.approx(0.9)
    assert view.seconds_left() == pytest.approx(20 * 0.25)
    resumed.close()
    view.end(1, "built")
    assert view.fraction() == 1.0 and view.seconds_left() == 0.0
    lines = out.getvalue().splitlines()
    assert lines and all(line.startswith("build all: [") for line in lines)
    assert "[2/2] b: built" in lines[-1] and "100% done" in lines[-1]


def test_until_enough_is_done_the_estimate_is_the_prior():
    clock = Clock()
    view = BuildView([1000.0], io.StringIO(), clock=clock, names=["a"])
    view.begin(0, {"trial": 1.0}, 0.0)
    bar = view.bar("s", 1000, 0, "trial")
    clock.t = 500.0
    bar.update(1)  # a slow start proves nothing yet
    assert view.seconds_left() == pytest.approx(999.0)


def test_ship_is_for_full_builds_of_dyngrasps_own(capsys):
    assert main(["build", "all", "--robot", "ur5", "--object", "cube", "--quick", "--ship"]) == 2
    assert "--ship writes full builds only" in capsys.readouterr().err


def test_a_model_trained_on_another_database_is_rebuilt(tmp_path, monkeypatch):
    """A user motion-aware model whose sidecar names another grasp database than the one
    found is not kept (and a grasp database of unknown settings neither)."""
    monkeypatch.setenv("DYNGRASP_DATA", str(tmp_path))
    quality = user_artifact_dir("quality") / "mico"
    quality.mkdir(parents=True)
    (quality / "nothing.npz").write_bytes(b"")
    (quality / "nothing.json").write_text(json.dumps({"quick": True, "database": {}}))
    level, why = artifact_level(Step("motion-aware", "mico", "nothing"))
    assert level is None and "grasp database is missing" in why
    grasps = user_artifact_dir("grasps") / "mico"
    grasps.mkdir(parents=True)
    (grasps / "nothing.npz").write_bytes(b"")
    (grasps / "nothing.json").write_text(json.dumps({"plan": {"candidates": 7}}))
    level, why = artifact_level(Step("grasps", "mico", "nothing"))
    assert level is None and "other settings" in why
