"""Hostile and careless input against the command line: every case exits 2 with exactly one
line on stderr (no traceback), runs no trial, and leaves every input file byte for byte
as it was, with no new file beside them but SQLite's own ``-wal`` / ``-shm``.

The classes: outputs that cannot be written (checked before any work), unreadable or
malformed input files, task lines outside their physical bounds, unknown or conflicting
names, numbers out of range or not finite, options that do nothing, foreign, damaged or
empty results databases, foreign or newer trial recordings and the viewer's flags, and Ray
addresses. Fast: a trial or a sweep reaching its
workers fails the test (they are replaced by functions that raise).

Beside them, the store's faults that need no command line: a full disk, two sweeps on one
database, a stale claim; and the processes: ``--workers`` capped, a worker whose parent
is gone exits quietly.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dyngrasp.bench.store import ResultStore
from dyngrasp.cli import main
from dyngrasp.errors import DyngraspError
from dyngrasp.motions import sample_task

ROW = {
    "robot": "ur5",
    "scenario": "linear",
    "object": "cube",
    "method": "simple",
    "distance_m": 0.4,
    "success": True,
    "grasp_time_s": 3.0,
    "sim_time_s": 9.0,
    "wall_s": 1.0,
    "failure_reason": None,
}
SIDECARS = ("-wal", "-shm")


def _line(**change) -> str:
    """A mico linear task line with ``change`` applied (not validated)."""
    d = sample_task("mico", "linear", "cube", 0, 0).to_dict()
    d.update(change)
    return json.dumps(d)


def _store(path: Path, rows: int = 50) -> Path:
    s = ResultStore(path)
    try:
        for i in range(rows):
            s.add(f"t{i}", i, {**ROW, "pad": "x" * 200})
    finally:
        s.close()
    return path


def _sqlite(path: Path, *sql: str) -> Path:
    c = sqlite3.connect(path)
    for q in sql:
        c.execute(q)
    c.commit()
    c.close()
    return path


def _recording(path: Path, version: int | None = None) -> Path:
    """A small trial recording (the scene at its first frame, no cycle), of ``version``
    (default: this code's)."""
    from dyngrasp.robots import get_robot
    from dyngrasp.sim.recording import TrialRecorder, save_recording
    from dyngrasp.sim.world import World

    world = World(sample_task("ur5", "linear", "cube", 0, 0), get_robot("ur5"), "primitive")
    try:
        recorder = TrialRecorder()
        recorder.start(world, None)
    finally:
        world.close()
    rec = recorder.recording({}, "simple", {}, {})
    if version is not None:
        rec.header["version"] = version
    return save_recording(path, rec)


@pytest.fixture
def f(template, tmp_path) -> dict[str, str]:
    """The input files of the cases, by name: a fresh copy of :func:`template`'s."""
    root, names = template
    shutil.copytree(root, tmp_path / "in")
    return {k: str(tmp_path / "in" / v) for k, v in names.items()}


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> tuple[Path, dict[str, str]]:
    """The input files, made once: their directory and their names (relative to it)."""
    d = tmp_path_factory.mktemp("template")
    (d / "dir").mkdir()
    files: dict[str, Path] = {"dir": d / "dir"}

    def text(name: str, content: str | bytes) -> None:
        p = d / name
        p.write_bytes(content if isinstance(content, bytes) else content.encode())
        files[name] = p

    tasks = [sample_task("mico", "circular", "cube", k, 0).to_json() for k in range(2)]
    text("tasks.jsonl", "\n".join(tasks) + "\n")
    text("deep.jsonl", "[" * 100_000 + "\n")
    text("latin1.jsonl", b"\xff\xfe\x00 not utf-8 \xe9\n")
    text("empty.jsonl", "")
    text("notjson.jsonl", "{robot: ur5\n")
    text("far.jsonl", _line(distance_m=100.0) + "\n")
    text("long.jsonl", _line(length_m=1e6) + "\n")
    text("fast.jsonl", _line(speed_mps=1000.0) + "\n")
    text("base.jsonl", _line(distance_m=0.01) + "\n")
    text("high.jsonl", _line(z_start_m=5.0) + "\n")
    text("nan.jsonl", _line(speed_mps=float("nan")) + "\n")
    text("seed.jsonl", _line(seed=-1) + "\n")
    drill = {"object": "power_drill", "pose": [0.5, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0]}
    text("drills.jsonl", _line(obstacles=[drill] * 50) + "\n")
    at_base = {"object": "power_drill", "pose": [0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0]}
    text("at_base.jsonl", _line(obstacles=[at_base]) + "\n")
    text("file.txt", "not a directory\n")
    files["good"] = _store(d / "good.sqlite")
    files["foreign"] = _sqlite(
        d / "foreign.sqlite", "CREATE TABLE users (id, name)", "INSERT INTO users VALUES (1, 'a')"
    )
    files["other"] = _sqlite(d / "other.sqlite", "CREATE TABLE trials (id, x)")
    files["empty_db"] = _sqlite(d / "empty.sqlite", "PRAGMA user_version = 7")
    files["zero_db"] = d / "zero.sqlite"
    files["zero_db"].write_bytes(b"")
    files["no_rows"] = _store(d / "no_rows.sqlite", rows=0)
    files["bad_json"] = _store(d / "bad_json.sqlite")
    _sqlite(files["bad_json"], "UPDATE trials SET result = '{not json' WHERE trial_id = 't3'")
    files["no_keys"] = _store(d / "no_keys.sqlite")
    _sqlite(files["no_keys"], """UPDATE trials SET result = '{"robot": 1}' WHERE trial_id = 't3'""")
    files["rec"] = _recording(d / "rec.dgrec.npz")
    files["newer_rec"] = _recording(d / "newer.dgrec.npz", version=99)
    files["corrupt"] = _store(d / "corrupt.sqlite")
    with open(files["corrupt"], "r+b") as fh:
        fh.seek(2 * 4096 + 100)
        fh.write(b"\xff" * 3000)
    for p in d.iterdir():  # no sidecars: each case starts from closed files
        if p.name.endswith(SIDECARS):
            p.unlink()
    return d, {k: str(v.relative_to(d)) for k, v in files.items()}


@pytest.fixture(autouse=True)
def no_work(monkeypatch):
    """A trial, a sweep's workers or a viewer starting fails the test."""
    import dyngrasp.bench.runner as runner
    import dyngrasp.pipeline.trial as trial
    import dyngrasp.viewer as viewer

    def ran(*args, **kw):
        raise AssertionError("a hostile input reached a trial")

    monkeypatch.setattr(trial, "run_trial", ran)
    monkeypatch.setattr(runner, "run_local", ran)
    monkeypatch.setattr(runner, "run_ray", ran)
    monkeypatch.setattr(viewer, "serve", ran)


def _hashes(root: Path) -> dict[Path, str]:
    return {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in root.rglob("*") if p.is_file()}


OUT = "@out"  # a path under the test's output directory


def _argv(template: list[str], f: dict[str, str], out: Path) -> list[str]:
    """``template`` with ``{name}`` replaced by input file ``name`` and ``@out/x`` by a
    path under ``out``."""
    argv = []
    for word in template:
        if word.startswith(OUT):
            word = str(out) + word[len(OUT) :]
        argv.append(re.sub(r"\{([^}]+)\}", lambda m: f[m.group(1)], word))
    return argv


SWEEP = ["bench", "--method", "simple", "--object", "cube", "--trials", "1"]
SWEEP += ["--objects", "primitive"]

CASES: list[tuple[str, list[str], str]] = [
    # ---------------------------------------------------------------- outputs
    ("urdf_out_dir", ["robot", "urdf", "--robot", "ur5", "--out", "{dir}"], "is a directory"),
    ("urdf_out_missing_dir", ["robot", "urdf", "--robot", "ur5", "--out", "@out/no/x"], "exist"),
    ("demo_out_file", ["demo", "--out", "{file.txt}"], "not a directory"),
    ("demo_out_under_file", ["demo", "--out", "{file.txt}/sub"], "not a directory"),
    ("demo_gif_dir", ["demo", "--out", "@out/d", "--gif", "{dir}"], "is a directory"),
    ("report_out_file", ["report", "--db", "{good}", "--out", "{file.txt}"], "not a directory"),
    ("run_video_dir", ["run", "--video", "{dir}"], "is a directory"),
    ("run_video_missing_dir", ["run", "--video", "@out/no/t.mp4"], "does not exist"),
    ("run_record_dir", ["run", "--record", "{dir}"], "is a directory"),
    ("run_record_missing_dir", ["run", "--record", "@out/no/t.dgrec.npz"], "does not exist"),
    ("bench_record_dir_file", [*SWEEP, "--record-dir", "{file.txt}", "--db", "@out/r"], "not a d"),
    (
        "bench_record_which_alone",
        [*SWEEP, "--record-which", "all", "--db", "@out/r"],
        "does nothing without --record-dir",
    ),
    ("bench_record_which_bad", [*SWEEP, "--record-which", "some", "--db", "@out/r"], "invalid"),
    (
        "tasks_out_dir",
        ["tasks", "--robot", "ur5", "--scenario", "linear", "--object", "cube"]
        + ["--n", "1", "--out", "{dir}"],
        "is a directory",
    ),
    (
        "tasks_plot_dir",
        ["tasks", "--robot", "ur5", "--scenario", "linear", "--object", "cube"]
        + ["--n", "1", "--out", "@out/t.jsonl", "--plot", "{dir}"],
        "is a directory",
    ),
    ("bench_db_dir", [*SWEEP, "--db", "{dir}"], "is a directory"),
    (
        "reach_plot_png_dir",
        ["reachability", "plot", "--robot", "ur5", "--png", "{dir}"],
        "is a directory",
    ),
    (
        "grasps_png_dir",
        ["grasps", "show", "--robot", "ur5", "--object", "cube", "--png", "{dir}"],
        "is a directory",
    ),
    ("prediction_png_dir", ["bench", "prediction", "--png", "{dir}"], "is a directory"),
    # ---------------------------------------------------------------- input files
    ("run_deep_json", ["run", "--task-file", "{deep.jsonl}"], "nested too deeply"),
    ("bench_deep_json", [*SWEEP[:3], "--task-file", "{deep.jsonl}", "--db", "@out/r"], "deeply"),
    ("run_not_utf8", ["run", "--task-file", "{latin1.jsonl}"], "not UTF-8"),
    ("run_task_file_dir", ["run", "--task-file", "{dir}"], "not a file"),
    ("run_task_file_missing", ["run", "--task-file", "@out/none.jsonl"], "no such task file"),
    ("run_not_json", ["run", "--task-file", "{notjson.jsonl}"], "not valid JSON"),
    ("run_empty_task_file", ["run", "--task-file", "{empty.jsonl}"], "has no tasks"),
    (
        "bench_empty_task_file",
        [*SWEEP[:3], "--task-file", "{empty.jsonl}", "--db", "@out/r"],
        "has no tasks",
    ),
    ("line_distance_100", ["run", "--task-file", "{far.jsonl}"], "'distance_m' must be in"),
    ("line_length_1e6", ["run", "--task-file", "{long.jsonl}"], "'length_m' must be in"),
    ("line_speed_1000", ["run", "--task-file", "{fast.jsonl}"], "'speed_mps' must be in"),
    ("line_through_base", ["run", "--task-file", "{base.jsonl}"], "'distance_m' must be in"),
    ("line_height_5", ["run", "--task-file", "{high.jsonl}"], "'z_start_m' must be"),
    ("line_nan_speed", ["run", "--task-file", "{nan.jsonl}"], "finite"),
    ("line_seed_negative", ["run", "--task-file", "{seed.jsonl}"], "'seed' must be in"),
    ("line_50_drills", ["run", "--task-file", "{drills.jsonl}"], "at most 10"),
    ("line_drill_at_base", ["run", "--task-file", "{at_base.jsonl}"], "from the base axis"),
    (
        "bench_line_distance_100",
        [*SWEEP[:3], "--task-file", "{far.jsonl}", "--db", "@out/r"],
        "'distance_m' must be in",
    ),
    ("view_missing", ["view", "@out/none.dgrec.npz"], "no such recording"),
    ("view_dir", ["view", "{dir}"], "not a file"),
    ("view_text_file", ["view", "{tasks.jsonl}"], "not a dyngrasp trial recording"),
    ("view_sqlite", ["view", "{good}"], "not a dyngrasp trial recording"),
    ("view_newer", ["view", "{newer_rec}"], "newer than this dyngrasp reads"),
    ("view_past_end", ["view", "{rec}", "--time-s", "100"], "past the end"),
    ("view_port_0", ["view", "{rec}", "--port", "0"], "--port"),
    ("view_port_huge", ["view", "{rec}", "--port", "70000"], "--port"),
    ("view_port_text", ["view", "{rec}", "--port", "http"], "--port"),
    ("view_time_negative", ["view", "{rec}", "--time-s", "-1"], "--time-s"),
    ("view_empty_host", ["view", "{rec}", "--host", " "], "--host is empty"),
    # ---------------------------------------------------------------- names and selectors
    ("run_unknown_predictor", ["run", "--predictor", "magic"], "--predictor"),
    ("bench_unknown_predictor", [*SWEEP, "--predictor", "magic", "--db", "@out/r"], "magic"),
    ("run_unknown_robot", ["run", "--robot", "r2d2"], "unknown robot 'r2d2'"),
    ("build_all_unknown_robot", ["build", "all", "--robot", "r2d2"], "unknown robot 'r2d2'"),
    (
        "build_all_ship_quick",
        ["build", "all", "--robot", "ur5", "--quick", "--ship"],
        "--ship writes full builds only",
    ),
    (
        "robot_add_not_a_urdf",
        [
            *["robot", "add", "arm", "--urdf", "{file.txt}", "--arm-joints", "a"],
            *["--gripper-joints", "b", "c", "--tcp-link", "t"],
        ],
        "not valid XML",
    ),
    (
        "robot_add_no_urdf",
        [
            *["robot", "add", "arm", "--urdf", "{dir}", "--arm-joints", "a"],
            *["--gripper-joints", "b", "c", "--tcp-link", "t"],
        ],
        "not a file",
    ),
    ("object_add_text", ["object", "add", "thing", "--mesh", "{file.txt}"], "format .txt"),
    ("object_add_bad_name", ["object", "add", "Thing!", "--mesh", "{file.txt}"], "not allowed"),
    ("robot_remove_unknown", ["robot", "remove", "nobody"], "no robot 'nobody' of yours"),
    ("run_unknown_method", ["run", "--method", "magic"], "--method"),
    ("bench_empty_object", [*SWEEP[:3], "--object", "", "--db", "@out/r"], "unknown object"),
    ("bench_empty_method", ["bench", "--method", ",", "--db", "@out/r"], "unknown method"),
    (
        "run_file_conflicting_robot",
        ["run", "--task-file", "{tasks.jsonl}", "--robot", "ur5"],
        "conflicts with --task-file",
    ),
    (
        "run_file_conflicting_scenario",
        ["run", "--task-file", "{tasks.jsonl}", "--scenario", "linear"],
        "conflicts with --task-file",
    ),
    (
        "run_file_conflicting_object",
        ["run", "--task-file", "{tasks.jsonl}", "--object", "sugar_box"],
        "conflicts with --task-file",
    ),
    (
        "bench_file_conflicting_robot",
        [*SWEEP[:3], "--task-file", "{tasks.jsonl}", "--robot", "ur5", "--db", "@out/r"],
        "conflicts with --task-file",
    ),
    (
        "bench_file_with_trials",
        [*SWEEP[:3], "--task-file", "{tasks.jsonl}", "--trials", "3", "--db", "@out/r"],
        "--trials does nothing",
    ),
    (
        "run_file_index_out_of_range",
        ["run", "--task-file", "{tasks.jsonl}", "--task-index", "2"],
        "out of range",
    ),
    # ---------------------------------------------------------------- numbers
    ("run_seed_negative", ["run", "--seed", "-1"], "--seed"),
    ("run_seed_huge", ["run", "--seed", str(10**30)], "--seed"),
    ("run_seed_not_int", ["run", "--seed", "1e3"], "--seed"),
    ("tasks_seed_negative", ["tasks", "--robot", "ur5", "--seed", "-5"], "--seed"),
    ("run_noise_1e300", ["run", "--pose-noise-mm", "1e300"], "--pose-noise-mm"),
    ("run_noise_deg_1000", ["run", "--pose-noise-deg", "1000"], "--pose-noise-deg"),
    ("run_rate_inf", ["run", "--pose-rate-hz", "inf"], "--pose-rate-hz"),
    ("run_rate_1e9", ["run", "--pose-rate-hz", "1e9"], "--pose-rate-hz"),
    ("run_latency_nan", ["run", "--pose-latency-ms", "nan"], "--pose-latency-ms"),
    ("run_latency_1e9", ["run", "--pose-latency-ms", "1e9"], "--pose-latency-ms"),
    ("run_clock_scale_inf", ["run", "--clock", "measured", "--clock-scale", "inf"], "scale"),
    ("run_clock_scale_1e6", ["run", "--clock", "measured", "--clock-scale", "1e6"], "scale"),
    ("run_speed_scale_1e6", ["run", "--speed-scale", "1e6"], "--speed-scale"),
    ("bench_speed_scale_0", [*SWEEP, "--speed-scale", "0", "--db", "@out/r"], "--speed-scale"),
    ("run_dropout_1", ["run", "--pose-dropout", "1"], "--pose-dropout"),
    ("tasks_n_1e8", ["tasks", "--robot", "ur5", "--n", "100000000"], "--n"),
    ("run_task_index_negative", ["run", "--task-index", "-1"], "--task-index"),
    ("bench_trials_0", [*SWEEP[:5], "--trials", "0", "--db", "@out/r"], "--trials"),
    ("bench_wall_limit_inf", [*SWEEP, "--wall-limit-s", "inf", "--db", "@out/r"], "wall-limit"),
    ("run_wall_limit_0", ["run", "--wall-limit-s", "0"], "--wall-limit-s"),
    ("bench_workers_0", [*SWEEP, "--workers", "0", "--db", "@out/r"], "--workers"),
    # ---------------------------------------------------------------- options that do nothing
    ("run_clock_scale_budget", ["run", "--clock-scale", "2"], "does nothing with --clock"),
    (
        "bench_clock_scale_budget",
        [*SWEEP, "--clock", "budget", "--clock-scale", "2", "--db", "@out/r"],
        "does nothing with --clock budget",
    ),
    (
        "run_kf_tuning_lstm",
        ["run", "--predictor", "lstm", "--kf-tuning", "original"],
        "does nothing with --predictor lstm",
    ),
    ("bench_address_local", [*SWEEP, "--address", "127.0.0.1:6379", "--db", "@out/r"], "ray"),
    # ---------------------------------------------------------------- results databases
    ("report_foreign", ["report", "--db", "{foreign}", "--out", "@out/rep"], "not a dyngrasp"),
    ("bench_foreign", [*SWEEP, "--db", "{foreign}"], "not a dyngrasp"),
    ("report_other_schema", ["report", "--db", "{other}", "--out", "@out/rep"], "columns id, x"),
    ("bench_other_schema", [*SWEEP, "--db", "{other}"], "columns id, x"),
    ("report_empty_sqlite", ["report", "--db", "{empty_db}", "--out", "@out/rep"], "no trials"),
    ("report_zero_bytes", ["report", "--db", "{zero_db}", "--out", "@out/rep"], "no trials"),
    ("report_no_rows", ["report", "--db", "{no_rows}", "--out", "@out/rep"], "no trial rows"),
    ("report_corrupt", ["report", "--db", "{corrupt}", "--out", "@out/rep"], "is damaged"),
    ("bench_corrupt", [*SWEEP, "--db", "{corrupt}"], "is damaged"),
    ("report_bad_json", ["report", "--db", "{bad_json}", "--out", "@out/rep"], "not JSON"),
    ("report_no_keys", ["report", "--db", "{no_keys}", "--out", "@out/rep"], "lacks scenario"),
    ("report_text_file", ["report", "--db", "{tasks.jsonl}", "--out", "@out/rep"], "not a dyn"),
    ("bench_text_file", [*SWEEP, "--db", "{tasks.jsonl}"], "not a dyngrasp"),
    ("report_missing", ["report", "--db", "@out/none.sqlite"], "no results database"),
    ("report_db_dir", ["report", "--db", "{dir}", "--out", "@out/rep"], "not a file"),
    # ---------------------------------------------------------------- Ray
    (
        "ray_malformed_address",
        [*SWEEP, "--backend", "ray", "--address", "not an address", "--db", "@out/r"],
        "is not a Ray address",
    ),
    (
        "ray_port_out_of_range",
        [*SWEEP, "--backend", "ray", "--address", "127.0.0.1:99999", "--db", "@out/r"],
        "is not a Ray address",
    ),
    (
        "ray_unreachable_address",
        [*SWEEP, "--backend", "ray", "--address", "127.0.0.1:1", "--db", "@out/r"],
        "cannot reach a Ray cluster",
    ),
]


def _exit(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as e:
        return e.code


@pytest.mark.parametrize("argv, expected", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_hostile_input_is_one_line_exit_2_and_changes_nothing(
    argv, expected, f, tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    inputs = Path(f["dir"]).parent
    before = _hashes(inputs)
    code = _exit(_argv(argv, f, out))
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and lines[0].startswith("dyngrasp: error: ")
    assert expected in lines[0]
    after = _hashes(inputs)
    assert {p: after[p] for p in before} == before
    assert all(p.name.endswith(SIDECARS) for p in set(after) - set(before)), set(after) - set(
        before
    )
    assert not [p for p in out.rglob("*") if p.is_file() and not p.name.endswith(SIDECARS)]


def test_at_least_sixty_cases():
    assert len(CASES) >= 60 and len({c[0] for c in CASES}) == len(CASES)


@pytest.mark.parametrize("command", ["run", "bench"])
def test_a_robot_without_artifacts_is_refused_with_the_command_that_builds_them(
    command, bare_robot, tmp_path, capsys
):
    db = tmp_path / "r.sqlite"
    argv = {
        "run": ["run", "--robot", bare_robot, "--method", "rm"],
        "bench": [*SWEEP[:2], "rm", *SWEEP[3:], "--robot", bare_robot, "--db", str(db)],
    }[command]
    assert _exit(argv) == 2
    [line] = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("dyngrasp: error: ") and f"build all --robot {bare_robot}" in line
    assert not db.exists()


# ---------------------------------------------------------------------------- the store
def test_a_foreign_database_gets_no_table(f):
    with pytest.raises(DyngraspError, match="not a dyngrasp results database"):
        ResultStore(f["foreign"])
    with sqlite3.connect(f["foreign"]) as c:
        tables = [r[0] for r in c.execute("SELECT name FROM sqlite_master WHERE type='table'")]
    assert tables == ["users"]


def test_a_full_disk_is_one_error_and_keeps_the_finished_rows(tmp_path):
    s = ResultStore(tmp_path / "r.sqlite")
    pages = s.db.execute("PRAGMA page_count").fetchone()[0]
    s.db.execute(f"PRAGMA max_page_count = {pages + 4}")
    added = 0
    with pytest.raises(DyngraspError, match="the disk is full; every finished row is kept"):
        for i in range(100):
            s.add(f"t{i}", i, {**ROW, "pad": "x" * 2000})
            added += 1
    assert 0 < added < 100 and s.count() == added
    s.close()
    r = ResultStore.open_readonly(tmp_path / "r.sqlite")
    try:
        assert len(r.results()) == added
    finally:
        r.close()


def test_two_sweeps_claim_each_trial_once_and_stale_claims_are_taken_over(tmp_path):
    db = tmp_path / "r.sqlite"
    a, b = ResultStore(db), ResultStore(db)
    b.pid = os.getppid()  # another live process
    try:
        assert a.claim("t1") and not b.claim("t1")
        assert b.claim("t2") and not a.claim("t2")
        a.add("t1", 0, ROW)
        assert not a.claim("t1") and not b.claim("t1")  # done
        gone = subprocess.run(
            [sys.executable, "-c", "import os; print(os.getpid())"],
            capture_output=True,
            text=True,
            check=True,
        )
        b.release("t2")
        b.pid = int(gone.stdout)  # a process that has exited
        assert b.claim("t3") and a.claim("t3")
    finally:
        a.close()
        b.close()
    with sqlite3.connect(db) as c:
        assert c.execute("SELECT COUNT(*) FROM claims").fetchone()[0] == 0


def test_report_writes_nothing_into_its_database(f, tmp_path):
    import dyngrasp.bench.report as report

    before = _hashes(Path(f["good"]).parent)
    report.load_rows(f["good"])
    after = _hashes(Path(f["good"]).parent)
    assert {p: after[p] for p in before} == before


# ---------------------------------------------------------------------------- processes
def test_workers_are_capped_at_the_cpu_count(tmp_path, monkeypatch, capsys):
    import dyngrasp.bench.runner as runner

    got = {}

    def fake(grid, db, **kw):
        got.update(kw)
        return {**runner.SweepStats(total=len(grid), skipped=0).as_dict(), "rows": 0}

    monkeypatch.setattr(runner, "run_sweep", fake)
    argv = [*SWEEP, "--workers", "999", "--db", str(tmp_path / "r.sqlite"), "--json"]
    assert main(argv) == 0
    assert got["workers"] == (os.cpu_count() or 1)
    assert "--workers 999 is more than" in capsys.readouterr().err


def _gone(pid: int) -> bool:
    """Whether process ``pid`` has exited (no such process, or a zombie nobody reaped)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state in ("Z", "X")


def _wait_for(predicate, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def test_a_worker_whose_parent_dies_exits_quietly(tmp_path):
    """A parent starts a worker and is killed; the worker exits and writes no traceback."""
    script = tmp_path / "parent.py"
    pidfile = tmp_path / "worker.pid"
    errfile = tmp_path / "worker.err"
    script.write_text(
        "import multiprocessing as mp, os, sys, time\n"
        "from dyngrasp.bench import runner\n"
        "def child(conn, pidfile, errfile):\n"
        "    sys.stderr = open(errfile, 'w', buffering=1)\n"
        "    open(pidfile, 'w').write(str(os.getpid()))\n"
        "    runner._worker(conn)\n"
        "if __name__ == '__main__':\n"
        "    ctx = mp.get_context('spawn')\n"
        "    parent, c = ctx.Pipe()\n"
        f"    p = ctx.Process(target=child, args=(c, {str(pidfile)!r}, {str(errfile)!r}))\n"
        "    p.start()\n"
        "    time.sleep(60)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    proc = subprocess.Popen([sys.executable, str(script)], env=env)
    worker = None
    try:
        assert _wait_for(lambda: pidfile.exists() and pidfile.read_text(), 60)
        worker = int(pidfile.read_text())
        proc.kill()
        proc.wait()
        assert _wait_for(lambda: _gone(worker), 10), "the orphaned worker did not exit"
    finally:
        if proc.poll() is None:
            proc.kill()
        if worker is not None and not _gone(worker):
            os.kill(worker, 9)
    assert "Traceback" not in errfile.read_text()
