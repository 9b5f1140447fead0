import csv
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest

from dyngrasp.bench.report import report, wilson
from dyngrasp.bench.runner import TrialSpec, build_grid, run_sweep
from dyngrasp.bench.store import ResultStore
from dyngrasp.errors import DyngraspError

OPTS = {"object_kind": "primitive"}


def _rows(db) -> list[str]:
    try:
        with sqlite3.connect(db) as c:
            return [r[0] for r in c.execute("SELECT trial_id FROM trials")]
    except sqlite3.OperationalError:  # the sweep has not created its table yet
        return []


def test_grid_is_deterministic_and_prefix_stable():
    a = build_grid(["ur5"], ["linear"], ["simple"], ["cube", "sugar_box"], 3, OPTS)
    b = build_grid(["ur5"], ["linear"], ["simple"], ["cube", "sugar_box"], 3, OPTS)
    c = build_grid(["ur5"], ["linear"], ["simple"], ["cube", "sugar_box"], 5, OPTS)
    assert [s.tid for s in a] == [s.tid for s in b]
    assert {s.tid for s in a} <= {s.tid for s in c}
    assert len({s.tid for s in c}) == len(c) == 10


def test_sweep_resumes_and_reports(tmp_path):
    db = tmp_path / "r.sqlite"
    grid = build_grid(["ur5"], ["linear"], ["simple"], ["cube"], 2, OPTS)
    s1 = run_sweep(grid[:1], str(db), workers=1, quiet=True)
    assert s1["ran"] == 1 and s1["rows"] == 1
    s2 = run_sweep(grid, str(db), workers=1, quiet=True)
    assert s2["skipped"] == 1 and s2["ran"] == 1 and s2["rows"] == 2
    # where the run trial's time went: every part, summing to its wall time
    from dyngrasp.pipeline.trial import TIMING_PARTS

    assert set(s2["parts_s"]) == set(TIMING_PARTS)
    assert sum(s2["parts_s"].values()) == pytest.approx(s2["trial_wall_s"], abs=0.02)
    assert 0 <= s2["outside_trials_s"] <= s2["wall_s"]
    assert sorted(_rows(db)) == sorted(s.tid for s in grid)
    table = report(str(db), str(tmp_path / "rep"))
    cell = table["dyngrasp"]["ur5"]["simple"]["linear"]
    # The cell is the stored trials': success rate, the mean grasp time of the successful
    # ones; the CSV adds the rate's Wilson interval.
    store = ResultStore(db)
    try:
        rows = store.results()
    finally:
        store.close()
    ok = [r for r in rows if r["success"]]
    assert cell["n"] == 2
    assert cell["success"] == len(ok) / 2
    if ok:
        assert cell["grasp_time_s"] == pytest.approx(np.mean([r["grasp_time_s"] for r in ok]))
    else:
        assert cell["grasp_time_s"] is None
    with open(tmp_path / "rep" / "table1_dyngrasp.csv", newline="") as f:
        [line] = list(csv.DictReader(f))
    assert (line["robot"], line["method"], line["scenario"], line["n"]) == (
        "ur5",
        "simple",
        "linear",
        "2",
    )
    assert float(line["success"]) == pytest.approx(len(ok) / 2)
    lo, hi = wilson(len(ok), 2)
    assert float(line["ci_low"]) == pytest.approx(lo, abs=1e-4)
    assert float(line["ci_high"]) == pytest.approx(hi, abs=1e-4)
    for f in ["table1", "per_object", "timing"]:
        assert (tmp_path / "rep" / f"{f}_dyngrasp.md").stat().st_size > 0
    for f in ["table1_dyngrasp.csv", "fig6_dyngrasp.png"]:
        assert (tmp_path / "rep" / f).stat().st_size > 0


def test_a_sweep_into_rows_of_another_version_is_refused_and_changes_nothing(tmp_path):
    db = tmp_path / "r.sqlite"
    grid = build_grid(["ur5"], ["linear"], ["simple"], ["cube"], 2, OPTS)
    run_sweep(grid[:1], str(db), workers=1, quiet=True)
    with sqlite3.connect(db) as c:
        (text,) = c.execute("SELECT result FROM trials").fetchone()
        old = {**json.loads(text), "version": "0.0.1"}
        c.execute("UPDATE trials SET result = ?", (json.dumps(old),))
    before = db.read_bytes()
    with pytest.raises(DyngraspError, match=r"dyngrasp 0\.0\.1.*--db NEW\.sqlite"):
        run_sweep(grid, str(db), workers=1, quiet=True)
    assert db.read_bytes() == before and _rows(db) == [grid[0].tid]


def _crashing_grid() -> list[TrialSpec]:
    """One trial that crashes inside the worker: its options are not a mapping (a spec
    the grid would never build), so the trial raises AttributeError, not bad input."""
    [spec] = build_grid(["ur5"], ["linear"], ["simple"], ["cube"], 1, OPTS)
    return [replace(spec, tid="crashes", options=["nope"])]


def test_a_trial_with_bad_input_stops_the_sweep_and_records_nothing(tmp_path):
    db = tmp_path / "r.sqlite"
    [spec] = build_grid(["ur5"], ["linear"], ["simple"], ["cube"], 1, OPTS)
    bad = replace(spec, tid="bad-input", options={"object_kind": "nope"})
    with pytest.raises(DyngraspError, match="object_kind: unknown value 'nope'.*no row recorded"):
        run_sweep([bad], str(db), workers=1, quiet=True)
    assert _rows(db) == []
    with sqlite3.connect(db) as c:
        assert c.execute("SELECT COUNT(*) FROM claims").fetchone()[0] == 0


def test_the_grid_refuses_an_invalid_option():
    with pytest.raises(
        DyngraspError, match="object_kind: unknown value 'nope': choose one of mesh, primitive"
    ):
        build_grid(["ur5"], ["linear"], ["simple"], ["cube"], 1, {"object_kind": "nope"})
    with pytest.raises(DyngraspError, match="unknown trial option 'pose_noise'"):
        build_grid(["ur5"], ["linear"], ["simple"], ["cube"], 1, {"pose_noise": 1.0})


def test_a_crashing_trial_is_recorded_not_lost(tmp_path):
    db = tmp_path / "r.sqlite"
    run_sweep(_crashing_grid(), str(db), workers=1, quiet=True)
    store = ResultStore(db)
    [row] = store.results()
    store.close()
    assert row["failure_reason"] == "crashed" and "AttributeError" in row["error"]


def test_killed_sweep_reruns_to_exactly_one_row_per_trial(tmp_path):
    db = tmp_path / "r.sqlite"
    argv = [
        sys.executable,
        "-m",
        "dyngrasp.cli",
        "bench",
        "--robot",
        "ur5",
        "--scenario",
        "linear",
        "--method",
        "simple",
        "--object",
        "cube",
        "--trials",
        "4",
        "--workers",
        "2",
        "--objects",
        "primitive",
        "--db",
        str(db),
        "--json",
    ]
    proc = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, start_new_session=True
    )
    deadline = time.time() + 240
    while time.time() < deadline and (not db.exists() or len(_rows(db)) < 1):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = len(_rows(db))
    assert 1 <= partial < 4
    out = subprocess.run(argv, capture_output=True, text=True, check=True)
    stats = json.loads(out.stdout)
    assert stats["skipped"] == partial and stats["rows"] == 4
    ids = _rows(db)
    assert len(ids) == len(set(ids)) == 4


def test_wilson_interval():
    lo, hi = wilson(87, 100)
    assert lo == pytest.approx(0.7902, abs=1e-3) and hi == pytest.approx(0.9224, abs=1e-3)
    assert wilson(0, 0) == (0.0, 1.0)


def test_ray_backend_runs_a_sweep(tmp_path):
    db = tmp_path / "r.sqlite"
    grid = build_grid(["ur5"], ["linear"], ["simple"], ["cube"], 2, OPTS)
    s = run_sweep(grid, str(db), backend="ray", quiet=True)
    assert s["ran"] == 2 and s["rows"] == 2


def test_rerun_failures_runs_crashed_trials_again(tmp_path):
    db = tmp_path / "r.sqlite"
    grid = _crashing_grid()
    run_sweep(grid, str(db), workers=1, quiet=True)
    again = run_sweep(grid, str(db), workers=1, quiet=True, rerun_failures=True)
    assert again["ran"] == 1 and again["rows"] == 1


def test_off_protocol_trials_feed_the_beyond_report_not_table1(tmp_path):
    db = tmp_path / "r.sqlite"
    paper = build_grid(["ur5"], ["linear"], ["simple"], ["cube"], 2, OPTS)
    noisy = build_grid(["ur5"], ["linear"], ["simple"], ["cube"], 2, {**OPTS, "pose_noise_mm": 5.0})
    fast = build_grid(["ur5"], ["linear"], ["simple"], ["cube"], 2, {**OPTS, "speed_scale": 2.0})
    assert fast[0].task["speed_mps"] == pytest.approx(2 * paper[0].task["speed_mps"])
    run_sweep(paper + noisy + fast, str(db), workers=1, quiet=True)
    stored = ResultStore(db)
    try:
        opts = sorted(json.dumps(r.get("options"), sort_keys=True) for r in stored.results())
    finally:
        stored.close()
    assert len(opts) == 6 and sum('"pose_noise_mm": 5.0' in o for o in opts) == 2
    table = report(str(db), str(tmp_path / "rep"))
    assert list(table) == ["dyngrasp"]  # the off-protocol rows are in no Table I
    assert table["dyngrasp"]["ur5"]["simple"]["linear"]["n"] == 2
    text = (tmp_path / "rep" / "beyond.md").read_text()
    assert "pose noise, position" in text and "conveyor speed" in text
    for f in ("success_vs_noise_mm.png", "success_vs_speed.png"):
        assert (tmp_path / "rep" / f).stat().st_size > 0


def test_a_sweep_records_the_trials_it_is_asked_to(tmp_path, capsys):
    from dyngrasp.bench.runner import recording_name
    from dyngrasp.cli import main
    from dyngrasp.sim.recording import load_recording

    db, rec_dir = tmp_path / "r.sqlite", tmp_path / "recordings"
    argv = ["bench", "--robot", "ur5", "--scenario", "linear", "--method", "rm"]
    argv += ["--object", "mustard_bottle", "--trials", "1", "--workers", "1", "--json"]
    assert (
        main([*argv, "--db", str(db), "--record-dir", str(rec_dir), "--record-which", "all"]) == 0
    )
    capsys.readouterr()
    store = ResultStore(db)
    [row] = store.results()
    store.close()
    [spec] = build_grid(["ur5"], ["linear"], ["rm"], ["mustard_bottle"], 1)
    [path] = rec_dir.iterdir()
    assert (
        path.name
        == recording_name(spec)
        == f"ur5_linear_mustard_bottle_rm_0_{spec.tid[:8]}.dgrec.npz"
    )
    rec = load_recording(path)
    assert rec.header["task"] == spec.task and rec.header["method"] == "rm"
    assert {k: rec.header["result"][k] for k in ("success", "grasp_time_s", "num_replans")} == {
        k: row[k] for k in ("success", "grasp_time_s", "num_replans")
    }


def test_only_the_outcomes_asked_for_keep_their_recording(tmp_path):
    from dyngrasp.bench.runner import keeps_recording, with_recordings

    assert keeps_recording("all", {"success": True}) and keeps_recording("all", {})
    assert keeps_recording("failures", {"success": False})
    assert not keeps_recording("failures", {"success": True})
    # a trial that crashes before its world exists has nothing to record, and a row
    db = tmp_path / "r.sqlite"
    grid = with_recordings(_crashing_grid(), str(tmp_path), "failures")
    run_sweep(grid, str(db), workers=1, quiet=True)
    store = ResultStore(db)
    [row] = store.results()
    store.close()
    assert row["failure_reason"] == "crashed" and not list(tmp_path.glob("*.dgrec.npz"))
    with pytest.raises(DyngraspError, match="unknown --record-which"):
        with_recordings(grid, str(tmp_path), "some")


def test_time_by_part_per_simulated_step():
    from dyngrasp.cli.sweep import time_by_part

    stats = {
        "sim_s": 1.0,  # 240 physics steps
        "parts_s": {"physics": 0.048, "controller": 0.024, "setup": 0.012, "judge": 0.0024},
        "outside_trials_s": 0.0,
    }
    first, second = time_by_part(stats).split("\n")
    assert first.startswith("time by part (s, summed over workers): physics 0.0 (56%)")
    assert second == (
        "per simulated step of 4.17 ms (us): physics 200, controller 100, setup 50, "
        "all 360 (20x real time leaves 208)"
    )
    assert "\n" not in time_by_part({**stats, "sim_s": 0.0})
