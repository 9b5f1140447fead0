"""A user's object end to end: a mesh the test writes (an L-shaped bracket), registered with
``dyngrasp object add``, its artifacts built for the UR5 with ``dyngrasp build all
--quick`` (the grasp database and the motion-aware model; the UR5's shipped
reachability map is kept), kept on a second run, and grasped off the moving conveyor in a
trial. About 25 s on a machine whose other core is busy (the motion-aware model trains
with torch)."""

from __future__ import annotations

import json

from dyngrasp.build_all import Step, artifact_level
from dyngrasp.cli import main
from test_user_objects import write_bracket


def test_a_user_object_is_built_quick_and_grasped_on_the_conveyor(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("DYNGRASP_DATA", str(tmp_path / "data"))
    monkeypatch.setenv("DYNGRASP_CACHE", str(tmp_path / "cache"))
    mesh = write_bracket(tmp_path / "bracket.obj")
    assert main(["object", "add", "bracket", "--mesh", str(mesh), "--mass-kg", "0.15"]) == 0
    capsys.readouterr()
    # Before its artifacts exist, a trial is refused with the command that builds them.
    trial = ["run", "--robot", "ur5", "--object", "bracket", "--scenario", "linear"]
    assert main([*trial, "--method", "rm"]) == 2
    assert "`dyngrasp build all --robot ur5 --object bracket`" in capsys.readouterr().err

    build = ["build", "all", "--robot", "ur5", "--object", "bracket", "--quick"]
    assert main(build) == 0
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    status = {r["step"]: (r["status"], r["level"]) for r in out["steps"]}
    assert status == {
        "grasps ur5/bracket": ("built", "quick"),
        "reachability ur5": ("kept", "full"),
        "motion-aware ur5/bracket": ("built", "quick"),
    }
    assert "about" in cap.err and "[3/3] motion-aware ur5/bracket: built" in cap.err
    grasps = next(r for r in out["steps"] if r["step"] == "grasps ur5/bracket")
    assert grasps["stats"]["kept"] == 10 and grasps["path"].startswith(str(tmp_path / "data"))
    # Run again, everything is kept.
    assert main(build) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["built"] == 0 and again["kept"] == 3
    assert artifact_level(Step("motion-aware", "ur5", "bracket"))[0] == "quick"

    assert main([*trial, "--method", "rm", "--task-index", "0", "--json"]) == 0
    row = json.loads(capsys.readouterr().out)
    assert row["object"] == "bracket" and row["method"] == "rm"
    assert row["success"] is True, row["failure_reason"]
    assert 0 < row["grasp_time_s"] < row["sim_time_s"]
