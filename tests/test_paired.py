"""Two sweeps paired trial by trial (`dyngrasp compare`), on fabricated rows."""

from __future__ import annotations

import gzip
import json
import lzma
from pathlib import Path

import pytest

from dyngrasp.bench.paired import compare, compare_markdown, pair_rows, sign_test_p
from dyngrasp.bench.store import ResultStore
from dyngrasp.cli import main


def _row(seed: int, success: bool, grasp: float | None, method: str = "rm", **kw) -> dict:
    row = {
        "robot": "ur5",
        "scenario": "linear",
        "object": "cube",
        "method": method,
        "seed": seed,
        "distance_m": 0.5,
        "theta_deg": 10.0,
        "speed_mps": 0.03,
        "success": success,
        "grasp_time_s": grasp,
        "failure_reason": None if success else "timeout",
        "sim_time_s": 10.0,
        "wall_s": 2.0,
        "version": "0.10.0",
    }
    return {**row, **kw}


OLD = [
    _row(1, True, 8.0),
    _row(2, True, 9.0),
    _row(3, False, None),
    _row(4, True, 7.0),
    _row(1, False, None, method="baseline"),
    _row(9, True, 5.0),  # no partner in NEW
]
NEW = [
    _row(1, True, 8.0),  # identical
    _row(2, True, 9.5),  # later
    _row(3, True, 6.0),  # gained
    _row(4, False, None, wall_s=1.0),  # lost
    _row(1, False, None, method="baseline"),  # identical
    _row(5, True, 5.0),  # no partner in OLD
]


def test_rows_pair_by_task_line_and_method():
    pairs = pair_rows(OLD, NEW)
    assert [(a["seed"], a["method"]) for a, _ in pairs] == [
        (1, "rm"),
        (2, "rm"),
        (3, "rm"),
        (4, "rm"),
        (1, "baseline"),
    ]
    # another task line with the same seed is another trial
    assert pair_rows([_row(1, True, 8.0, distance_m=0.6)], [_row(1, True, 8.0)]) == []


def test_cells_and_totals_by_hand():
    result = compare(OLD, NEW)
    rm = next(c for c in result["cells"] if c["method"] == "rm")
    assert (rm["n"], rm["old"], rm["new"], rm["gained"], rm["lost"]) == (4, 3, 3, 1, 1)
    assert rm["identical"] == 1
    assert rm["grasp_time_diff_s"] == pytest.approx(0.25)  # (0 + 0.5) / 2
    t = result["total"]
    assert (t["n"], t["old"], t["new"], t["identical"]) == (5, 3, 3, 2)
    assert t["p"] == 1.0
    assert t["old_sim_per_wall"] == 5.0  # 50 s over 10 s
    assert t["new_sim_per_wall"] == pytest.approx(50 / 9, abs=0.01)
    text = compare_markdown(result, "contact", "kinematic")
    assert "| ur5 | linear | rm | 4 | 3 | 3 | 1 | 1 | 1 | +0.250 |" in text
    assert "1 gained and 1 lost" in text


def test_sign_test_by_hand():
    assert sign_test_p(0, 0) == 1.0
    assert sign_test_p(1, 1) == 1.0
    assert sign_test_p(5, 0) == pytest.approx(2 / 32)
    assert sign_test_p(0, 10) == pytest.approx(2 / 1024)
    assert sign_test_p(7, 3) == sign_test_p(3, 7)


def _db(path, rows) -> str:
    store = ResultStore(path)
    try:
        for i, row in enumerate(rows):
            assert store.add(f"t{i}", i, row, options={"object_kind": "primitive"})
    finally:
        store.close()
    return str(path)


def test_the_command_writes_markdown_and_prints_json(tmp_path, capsys):
    old, new = _db(tmp_path / "old.sqlite", OLD), _db(tmp_path / "new.sqlite", NEW)
    md = tmp_path / "paired.md"
    assert main(["compare", "--old", old, "--new", new, "--md", str(md), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["total"]["n"] == 5
    assert md.read_text().startswith("| robot | scenario | method |")


def test_bad_inputs_are_one_line_and_exit_2(tmp_path, capsys):
    old = _db(tmp_path / "old.sqlite", OLD)
    other = _db(tmp_path / "other.sqlite", [_row(77, True, 1.0)])
    gz = tmp_path / "old.sqlite.gz"
    gz.write_bytes(gzip.compress(Path(old).read_bytes()))
    xz = tmp_path / "old.sqlite.xz"
    xz.write_bytes(lzma.compress(Path(old).read_bytes()))
    for args, words in (
        (["--old", old, "--new", old], "same database"),
        (["--old", str(gz), "--new", other], "gunzip -k"),
        (["--old", str(xz), "--new", other], "xz -dk"),
        (["--old", old, "--new", other, "--md", str(tmp_path / "no" / "t.md")], "does not exist"),
        (["--old", old, "--new", str(tmp_path / "none.sqlite")], "no results database"),
        (["--old", old, "--new", other], "share no trial"),
    ):
        assert main(["compare", *args]) == 2
        err = capsys.readouterr().err.strip()
        assert words in err and "\n" not in err
    assert gzip.decompress(gz.read_bytes()) == Path(old).read_bytes()
    assert lzma.decompress(xz.read_bytes()) == Path(old).read_bytes()
