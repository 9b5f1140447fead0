"""The report of a results database: both grasp-time metrics, one Table I per protocol,
mixed versions marked, factor-study rows kept out of Table I, the methods' ordering and
the agreement with the paper, on fabricated rows (no trial runs)."""

from __future__ import annotations

import csv
import json

import pytest

from dyngrasp.bench.report import (
    method_ordering,
    ordering_claims,
    paper_agreement,
    report,
    success_by_distance,
    summarise,
    table1_markdown,
    write_report,
)
from dyngrasp.bench.store import ResultStore
from dyngrasp.cli import main
from dyngrasp.options import PROTOCOLS

DYNGRASP = {"object_kind": "primitive"}
PAPER = {**DYNGRASP, "protocol": "paper", **PROTOCOLS["paper"]}


def _row(
    method: str = "rm",
    success: bool = True,
    grasp: float | None = 8.0,
    sim: float = 10.0,
    reason: str | None = None,
    version: str = "0.8.0",
    robot: str = "ur5",
    scenario: str = "linear",
    distance: float = 0.5,
    obj: str = "cube",
) -> dict:
    """A result row as a trial writes it (the fields the report reads)."""
    if not success and reason is None:
        reason = "missed"
    return {
        "robot": robot,
        "scenario": scenario,
        "object": obj,
        "method": method,
        "distance_m": distance,
        "success": success,
        "grasp_time_s": grasp if success or reason not in ("crashed", "wall_limit") else None,
        "sim_time_s": 0.0 if reason in ("crashed", "wall_limit") else sim,
        "wall_s": 1.0,
        "failure_reason": None if success else reason,
        "version": version,
        "cycle_ms_p50": None if reason in ("crashed", "wall_limit") else 20.0,
        "cycle_ms_p99": None if reason in ("crashed", "wall_limit") else 40.0,
        "planner_ms_p50": None,
        "planner_ms_p99": None,
    }


def _db(tmp_path, rows: list[tuple[dict, dict]]) -> str:
    """A results database of ``rows``, each (result row, options)."""
    path = tmp_path / "r.sqlite"
    store = ResultStore(path)
    try:
        for i, (row, options) in enumerate(rows):
            assert store.add(f"t{i}", i, row, options=options)
    finally:
        store.close()
    return str(path)


@pytest.fixture
def db(tmp_path) -> str:
    """Two protocols; a dyngrasp cell of two versions; failures, a crash, a wall limit;
    two rows off their protocol's preset (a pose-noise study and a paper row at the rated
    arm limits)."""
    return _db(
        tmp_path,
        [
            # dyngrasp, ur5 rm linear: all 0.8.0
            (_row(grasp=8.0, sim=12.0, distance=0.3), DYNGRASP),
            (_row(grasp=10.0, sim=14.0, distance=0.4), DYNGRASP),
            (_row(success=False, grasp=15.0, sim=20.0, distance=0.7), DYNGRASP),
            (_row(success=False, reason="crashed", distance=0.8), DYNGRASP),
            # dyngrasp, ur5 baseline linear: one row of each version
            (_row("baseline", grasp=6.0, sim=7.0, version="0.7.0", distance=0.3), DYNGRASP),
            (_row("baseline", False, None, 30.0, "timeout", distance=0.8), DYNGRASP),
            # paper, ur5 rm linear
            (_row(grasp=7.0, sim=9.0), PAPER),
            (_row(success=False, reason="wall_limit"), PAPER),
            # off their protocol's preset
            (_row(success=False, sim=25.0), {**DYNGRASP, "pose_noise_mm": 5.0}),
            (_row(grasp=1.0, sim=2.0), {**PAPER, "arm_limits": "rated"}),
        ],
    )


def test_both_time_means_by_hand(db):
    table = report(db)
    rm = table["dyngrasp"]["ur5"]["rm"]["linear"]
    # n and success count the crash; the success mean is (8 + 10) / 2; the all-trials
    # mean counts the failure at its end, 20 s, and leaves out the crash: (8 + 10 + 20) / 3
    assert rm["n"] == 4 and rm["success"] == 0.5
    assert rm["grasp_time_s"] == pytest.approx(9.0)
    assert rm["grasp_time_all_s"] == pytest.approx(38.0 / 3)
    base = table["dyngrasp"]["ur5"]["baseline"]["linear"]
    assert base["grasp_time_s"] == pytest.approx(6.0)
    assert base["grasp_time_all_s"] == pytest.approx(18.0)  # (6 + 30) / 2
    paper = table["paper"]["ur5"]["rm"]["linear"]
    assert (paper["n"], paper["success"]) == (2, 0.5)
    assert paper["grasp_time_s"] == paper["grasp_time_all_s"] == pytest.approx(7.0)


def test_a_cell_of_only_unfinished_trials_has_no_times():
    [crashed] = summarise([_row(success=False, reason="crashed")], ("method",)).values()
    assert (crashed["n"], crashed["n_timed"], crashed["success"]) == (1, 0, 0.0)
    assert crashed["grasp_time_s"] is None and crashed["grasp_time_all_s"] is None


def test_the_json_nests_protocol_robot_method_scenario(db):
    table = report(db)
    assert json.loads(json.dumps(table)) == table
    assert list(table) == ["dyngrasp", "paper"]
    assert {p: {r: sorted(m) for r, m in t.items()} for p, t in table.items()} == {
        "dyngrasp": {"ur5": ["baseline", "rm"]},
        "paper": {"ur5": ["rm"]},
    }
    cell = table["paper"]["ur5"]["rm"]["linear"]
    assert set(cell) == {"success", "grasp_time_s", "grasp_time_all_s", "n", "version"}


def test_rows_off_their_protocol_are_in_no_table1(db, tmp_path):
    table, written = write_report(db, str(tmp_path / "rep"))
    # the pose-noise row and the paper row at rated limits: neither n counts them
    assert table["dyngrasp"]["ur5"]["rm"]["linear"]["n"] == 4
    assert table["paper"]["ur5"]["rm"]["linear"]["n"] == 2
    beyond = (tmp_path / "rep" / "beyond.md").read_text()
    assert "pose noise, position" in beyond
    assert "on no curve here: 1." in beyond  # the paper row at rated limits


def test_mixed_versions_are_marked_in_that_cell_only(db, tmp_path):
    table, _ = write_report(db, str(tmp_path / "rep"))
    assert table["dyngrasp"]["ur5"]["baseline"]["linear"]["version"] == "0.7.0+0.8.0"
    assert table["dyngrasp"]["ur5"]["rm"]["linear"]["version"] == "0.8.0"
    md = (tmp_path / "rep" / "table1_dyngrasp.md").read_text()
    rows = {line.split(" | ")[0]: line for line in md.splitlines() if line.startswith("| ")}
    assert "⚠ mixed versions 0.7.0+0.8.0" in rows["| Baseline"]
    assert "⚠" not in rows["| Ours (R+M)"]
    assert md.count("⚠ mixed versions") == 1
    assert "versions 0.7.0, 0.8.0. ⚠ 1 cell mixes versions." in md.split("\n")[2]
    assert "## ur5 (versions 0.7.0, 0.8.0)\n\n| method | linear |" in md  # the table's header
    paper_md = (tmp_path / "rep" / "table1_paper.md").read_text()
    assert "⚠" not in paper_md and "version 0.8.0" in paper_md
    with open(tmp_path / "rep" / "table1_dyngrasp.csv", newline="") as f:
        lines = {r["method"]: r for r in csv.DictReader(f)}
    assert lines["baseline"]["version"] == "0.7.0+0.8.0"
    assert float(lines["rm"]["grasp_time_all_s"]) == pytest.approx(38.0 / 3, abs=1e-3)
    assert float(lines["rm"]["grasp_time_s"]) == pytest.approx(9.0)
    # the paper's ur5 rm linear: 0.874, 8.134 s (all trials)
    assert float(lines["rm"]["paper_grasp_time_s"]) == pytest.approx(8.134)
    assert float(lines["rm"]["grasp_time_all_diff_s"]) == pytest.approx(38 / 3 - 8.134, abs=1e-3)
    per_object = (tmp_path / "rep" / "per_object_dyngrasp.md").read_text()
    assert per_object.count("⚠ mixed versions 0.7.0+0.8.0") == 1


def test_the_files_written_per_protocol(db, tmp_path):
    out = tmp_path / "rep"
    _, written = write_report(db, str(out))
    expected = {
        f"{stem}_{p}.{ext}"
        for p in ("dyngrasp", "paper")
        for stem, ext in [
            ("table1", "md"),
            ("table1", "csv"),
            ("per_object", "md"),
            ("outcomes", "md"),
            ("timing", "md"),
            ("fig6", "png"),
        ]
    }
    expected |= {"beyond.md", "success_vs_noise_mm.png"}
    assert {p.name for p in written} == expected
    assert {p.name for p in out.iterdir()} == expected  # no un-suffixed table1.md
    assert all(p.stat().st_size > 0 for p in written)


def test_the_command_prints_the_json_or_the_files(db, tmp_path, capsys):
    out = str(tmp_path / "rep")
    assert main(["report", "--db", db, "--out", out, "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == report(db)
    assert main(["report", "--db", db, "--out", out]) == 0
    text = capsys.readouterr().out
    assert text.startswith(f"wrote into {out}: ")
    for name in ("table1_dyngrasp.md", "fig6_paper.png", "beyond.md"):
        assert name in text


def _ordering_rows() -> list[dict]:
    """UR5 cells beside the paper's: rm linear 9/10 (8 s; the failure ends at 10 s), rm
    obstacles 0/10 (ending at 20 s), reach linear 9/20 (8 s; failures at 10 s), motion
    linear 0/1 (at 5 s), baseline linear 2 crashes, nopred linear 1/1 (8 s); and rm+
    linear, which the paper has not."""
    rows = [_row("rm") for _ in range(9)] + [_row("rm", False, None, 10.0)]
    rows += [_row("rm", False, None, 20.0, scenario="obstacles") for _ in range(10)]
    rows += [_row("reach") for _ in range(9)] + [_row("reach", False, None) for _ in range(11)]
    rows += [_row("motion", False, None, 5.0)]
    rows += [_row("baseline", False, reason="crashed") for _ in range(2)]
    rows += [_row("nopred"), _row("rm+")]
    return rows


def test_method_ordering_and_claims_by_hand():
    table = summarise(_ordering_rows(), ("robot", "method", "scenario"))["ur5"]
    ordering = method_ordering(table)
    # rm: (0.9 + 0.0) / 2 over two columns, tied with reach's 9/20 (ties: the paper's order)
    assert [(m, k) for m, _, k in ordering] == [
        ("nopred", 1),
        ("rm", 2),
        ("reach", 1),
        ("motion", 1),
        ("baseline", 1),
    ]
    assert [s for _, s, _ in ordering] == pytest.approx([1.0, 0.45, 0.45, 0.0, 0.0])
    assert ordering_claims(ordering) == [
        ("rm >= reach", True),
        ("reach > motion", True),
        ("motion > baseline", False),  # a tie is not "greater"
        ("rm > nopred", False),
    ]


def test_agreement_with_the_paper_by_hand():
    table = summarise(_ordering_rows(), ("robot", "method", "scenario"))["ur5"]
    # Paper (UR5): rm linear 0.874 / 8.134 s, rm obstacles 0.854 / 9.104, reach linear
    # 0.857 / 8.730, motion linear 0.744 / 9.976, baseline linear 0.676 / 12.64, nopred
    # linear 0.284 / 10.31. Our Wilson intervals: 9/10 [0.596, 0.982] holds 0.874; 0/10
    # [0, 0.278] not 0.854; 9/20 [0.258, 0.658] not 0.857; 0/1 [0, 0.793] holds 0.744;
    # 0/2 [0, 0.658] not 0.676; 1/1 [0.207, 1] holds 0.284: 3 of 6.
    # All-trials times: rm linear (9 x 8 + 10) / 10 = 8.2 (within 30% of 8.134), rm
    # obstacles 20 (not), reach (9 x 8 + 11 x 10) / 20 = 9.1 (within), motion 5 (not),
    # nopred 8 (within); baseline's crashes have no time: 3 of 5.
    assert paper_agreement("ur5", table) == {
        "cells": 6,
        "success_inside": 3,
        "timed": 5,
        "time_within": 3,
    }
    md = table1_markdown({"ur5": table})
    assert "nopred 1.000 (1 col, paper 0.284), rm 0.450 (2 cols, paper 0.864)" in md
    assert "rm >= reach yes, reach > motion yes, motion > baseline NO, rm > nopred NO" in md
    assert "inside our 95% interval in 3 of 6" in md
    assert "within ±30% of its time in 3 of 5" in md


def test_success_by_distance_in_five_bins(tmp_path):
    rows = [
        _row("rm", True, distance=0.3),
        _row("rm", False, None, distance=0.8),
        _row("baseline", False, None, distance=0.3),
        _row("baseline", False, None, distance=0.8),
        _row("baseline", True, distance=0.65),
        _row("motion", True, distance=0.5, scenario="circular"),  # not linear: not binned
    ]
    [(robot, (edges, per))] = success_by_distance(rows).items()
    assert robot == "ur5"
    assert edges == pytest.approx([0.3, 0.4, 0.5, 0.6, 0.7, 0.8])
    assert per["rm"] == [(1.0, 1), (None, 0), (None, 0), (None, 0), (0.0, 1)]
    assert per["baseline"] == [(0.0, 1), (None, 0), (None, 0), (1.0, 1), (0.0, 1)]
    assert set(per) == {"rm", "baseline"}
    _, _ = write_report(_db(tmp_path, [(r, DYNGRASP) for r in rows]), str(tmp_path / "rep"))
    md = (tmp_path / "rep" / "table1_dyngrasp.md").read_text()
    section = md[md.index("## Success by distance (linear)") :]
    assert "| method | 0.30–0.40 m | 0.40–0.50 m |" in section
    assert "| rm | 1.00 (1) | – | – | – | 0.00 (1) |" in section
    assert "| baseline | 0.00 (1) | – | – | 1.00 (1) | 0.00 (1) |" in section


def test_outcomes_count_how_each_cell_ended():
    from dyngrasp.bench.report import outcomes_markdown

    rows = [
        _row("rm"),
        _row("rm", success=False, reason="timeout", grasp=None, sim=20.0),
        _row("rm", success=False, reason="knocked_over", grasp=None),
        _row("rm", success=False, reason="knocked_over", grasp=7.0),
        {**_row("baseline", success=False, reason="timeout", grasp=None), "num_grasp_switches": 4},
    ]
    lines = outcomes_markdown(rows).splitlines()
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    assert head[:6] == ["robot", "scenario", "method", "n", "ok", "knocked_over"]
    cells = {
        ln.split("|")[3].strip(): [c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:]
    }
    rm = dict(zip(head, cells["rm"], strict=True))
    assert (rm["n"], rm["ok"], rm["knocked_over"], rm["timeout"]) == ("4", "1", "2", "1")
    assert (rm["approached"], rm["knocked over before"]) == ("2", "1")
    assert dict(zip(head, cells["baseline"], strict=True))["switches"] == "4.0"
    assert rm["original verdict"] == "–"  # rows without the target's rise


def test_the_original_verdict_counts_a_target_left_on_a_rising_pad():
    from dyngrasp.bench.report import outcomes_markdown
    from dyngrasp.sim.judge import original_verdict

    rows = [
        {**_row("rm"), "object_rise_m": 0.08},
        {**_row("rm", success=False, reason="missed", grasp=7.0), "object_rise_m": 0.12},
        {**_row("rm", success=False, reason="missed", grasp=7.0), "object_rise_m": 0.01},
        {**_row("rm", success=False, reason="timeout", grasp=None), "object_rise_m": 0.2},
        {**_row("rm", success=False, reason="knocked_over", grasp=7.0), "object_rise_m": 0.2},
    ]
    assert [original_verdict(r) for r in rows] == [True, True, False, False, False]
    lines = outcomes_markdown(rows).splitlines()
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    rm = dict(zip(head, [c.strip() for c in lines[2].strip("|").split("|")], strict=True))
    assert (rm["ok"], rm["original verdict"]) == ("1", "2")


def test_knock_overs_are_told_apart_by_what_the_arm_did_at_its_first_touch():
    from dyngrasp.bench.report import knock_overs_markdown, touch_kind

    def touch(status, speed, latest="tracking"):
        return {"t": 3.0, "links": ["left_finger"], "status": status, "latest": latest,
                "speed": speed}  # fmt: skip

    ko = {"success": False, "failure_reason": "knocked_over", "grasp_time_s": None}
    rows = [
        {**_row("rm+"), **ko, "first_touch": touch("tracking", 0.0, "plan_failed")},
        {**_row("rm+"), **ko, "first_touch": touch("tracking", 0.0, "path_blocked")},
        {**_row("rm+"), **ko, "first_touch": touch("tracking", 0.0, "plan_failed")},
        {**_row("rm+"), **ko, "first_touch": touch("tracking", 0.9)},
        {**_row("rm+"), **ko, "first_touch": touch("approaching", 0.2, "approaching")},
        {**_row("rm+"), **ko, "first_touch": None},
        {**_row("rm+"), **ko},
        {**_row("rm+"), "first_touch": None},
    ]
    assert [touch_kind(r) for r in rows] == [
        "resting", "resting", "resting", "moving", "approaching", "no touch", None, "no touch"
    ]  # fmt: skip
    lines = knock_overs_markdown(rows).splitlines()
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    cell = dict(zip(head, [c.strip() for c in lines[2].strip("|").split("|")], strict=True))
    assert cell["knocked over"] == "7"
    assert (cell["resting"], cell["moving"], cell["approaching"]) == ("3", "1", "1")
    assert (cell["no touch"], cell["unrecorded"]) == ("1", "1")
    assert cell["latest status (resting or moving)"] == "plan_failed 2, path_blocked 1, tracking 1"
    assert knock_overs_markdown([_row("rm")]) == "No knock-overs.\n"
