"""The command line: each command's own flags, one-line errors, ``--robot all``, ``--json``
everywhere, and ``run --task-index``.

Fast: the commands that run trials or benchmarks get their work function replaced (the
CLI's part is what reaches it and what it prints); one real trial (``simple``, primitive
objects) checks the run path end to end.
"""

from __future__ import annotations

import argparse
import json

import pytest

from dyngrasp.cli import build_parser, main
from dyngrasp.cli.common import MAX_COUNT, literal_help, missing_artifacts, robots_arg
from dyngrasp.motions import read_tasks, sample_task
from dyngrasp.objects import object_names
from dyngrasp.options import METHOD, OPTIONS, option
from dyngrasp.robots import robot_names


def _leaves(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    """Every command's parser, by its words (``("bench", "planning")``, ``("robot", "info")``)."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield path, parser
        return
    for name, p in subs[0].choices.items():
        yield from _leaves(p, path + tuple(name.split(" ")))


COMMANDS = dict(_leaves(build_parser()))


def _flags(p: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    return {s: a for a in p._actions for s in a.option_strings}


def _exit(argv: list[str]) -> int:
    """main's return code, or the code of the SystemExit argparse raises."""
    try:
        return main(argv)
    except SystemExit as e:
        return e.code


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    return err


def test_the_commands():
    assert set(COMMANDS) == {
        ("robot", "urdf"),
        ("robot", "info"),
        ("robot", "add"),
        ("robot", "remove"),
        ("objects",),
        ("object", "add"),
        ("object", "remove"),
        ("tasks",),
        ("run",),
        ("demo",),
        ("bench",),
        ("bench", "planning"),
        ("bench", "prediction"),
        ("bench", "reachability"),
        ("bench", "motion-aware"),
        ("report",),
        ("compare",),
        ("build", "all"),
        ("build", "grasps"),
        ("build", "reachability"),
        ("build", "motion-aware"),
        ("build", "predictor"),
        ("grasps", "show"),
        ("reachability", "plot"),
        ("view",),
    }


def test_bench_is_the_sweep_and_bench_part_its_own_command():
    from dyngrasp.cli import parts, sweep

    a = build_parser().parse_args(["bench", "--robot", "ur5", "--scenario", "linear"])
    assert (
        a.fn is sweep.cmd_sweep and a.trials is None
    )  # DEFAULT_TRIALS, or every line of --task-file
    a = build_parser().parse_args(["bench", "planning", "--robot", "mico", "--problems", "100"])
    assert a.fn is parts.cmd_planning and (a.robot, a.problems) == ("mico", 100)
    assert not hasattr(a, "trials") and not hasattr(a, "predictor")
    a = build_parser().parse_args(["bench", "prediction", "--noise-mm", "5"])
    assert a.fn is parts.cmd_prediction and a.noise_mm == 5.0 and not hasattr(a, "robot")


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["bench", "--problems", "5"], "--problems"),
        (["bench", "--seed", "3"], "--seed"),
        (["bench", "--noise-mm", "1"], "--noise-mm"),
        (["bench", "planning", "--trials", "3"], "--trials"),
        (["bench", "planning", "--predictor", "kf"], "--predictor"),
        (["bench", "prediction", "--robot", "ur5"], "--robot"),
        (["bench", "reachability", "--png", "x.png"], "--png"),
        (["bench", "motion-aware", "--seed", "1"], "--seed"),
        (["build", "predictor", "--robot", "ur5"], "--robot"),
        (["build", "reachability", "--object", "cube"], "--object"),
        (["build", "grasps", "--attempts", "5"], "--attempts"),
        (["objects", "--robot", "ur5"], "--robot"),
        (["robot", "info", "--robot", "ur5", "--out", "x"], "--out"),
        (["report", "--db", "x.sqlite", "--method", "rm"], "--method"),
        (["demo", "--robot", "mico"], "--robot"),
        (
            [
                "tasks",
                "--robot",
                "ur5",
                "--scenario",
                "linear",
                "--object",
                "cube",
                "--n",
                "1",
                "--out",
                "t.jsonl",
                "--predictor",
                "kf",
            ],
            "--predictor",
        ),
        (["grasps", "show", "--robot", "ur5", "--object", "cube", "--trials", "2"], "--trials"),
    ],
)
def test_a_flag_the_command_does_not_use_is_rejected(argv, flag, capsys):
    assert _exit(argv) == 2
    err = _one_line(capsys)
    assert "unrecognized arguments" in err and flag in err


def _bad_value(o) -> str:
    if o.names() is not None:
        return "nope"
    return str(o.low - 1) if o.low is not None else "x"


@pytest.mark.parametrize("command", ["run", "demo", "bench"])
@pytest.mark.parametrize("o", OPTIONS, ids=lambda o: o.name)
def test_a_bad_option_value_exits_2_naming_the_option(command, o, capsys):
    assert _exit([command, o.cli_flag, _bad_value(o)]) == 2
    err = _one_line(capsys)
    assert f"argument {o.cli_flag}:" in err
    assert _exit([command, o.cli_flag, "x"]) == 2
    assert f"argument {o.cli_flag}:" in _one_line(capsys)


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["run", "--task-index", str(MAX_COUNT)], "--task-index"),
        (["run", "--task-index", "-1"], "--task-index"),
        (["run", "--seed", "-1"], "--seed"),
        (["demo", "--task-index", "x"], "--task-index"),
        (
            [
                "tasks",
                "--robot",
                "ur5",
                "--scenario",
                "linear",
                "--object",
                "cube",
                "--n",
                str(MAX_COUNT + 1),
                "--out",
                "t.jsonl",
            ],
            "--n",
        ),
        (
            [
                "tasks",
                "--robot",
                "ur5",
                "--scenario",
                "linear",
                "--object",
                "cube",
                "--n",
                "1",
                "--out",
                "t.jsonl",
                "--speed-scale",
                "0",
            ],
            "--speed-scale",
        ),
        (["bench", "--trials", "0"], "--trials"),
        (["bench", "--trials", str(MAX_COUNT + 1)], "--trials"),
        (["bench", "--method", "rm", "--wall-limit-s", "0"], "--wall-limit-s"),
        (["bench", "planning", "--problems", "0"], "--problems"),
        (["bench", "prediction", "--noise-mm", "-1"], "--noise-mm"),
        (["build", "motion-aware", "--attempts", "0"], "--attempts"),
    ],
)
def test_bad_counts_and_indices_exit_2_naming_the_flag(argv, flag, capsys):
    assert _exit(argv) == 2
    assert f"argument {flag}:" in _one_line(capsys)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["bench", "--robot", "r2d2", "--db", "x.sqlite"], "unknown robot 'r2d2'"),
        (["bench", "--method", "rm,magic", "--db", "x.sqlite"], "unknown method 'magic'"),
        (["bench", "--scenario", "linear,spiral", "--db", "x.sqlite"], "unknown scenario 'spiral'"),
        (["bench", "--object", "cube,banana", "--db", "x.sqlite"], "unknown object 'banana'"),
        (["bench", "planning", "--robot", "r2d2"], "unknown robot 'r2d2'"),
        (["build", "grasps", "--robot", "ur5,r2d2"], "unknown robot 'r2d2'"),
        (["grasps", "show", "--robot", "all", "--object", "cube"], "unknown robot 'all'"),
    ],
)
def test_unknown_names_exit_2_naming_them(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _exit(argv) == 2
    assert message in _one_line(capsys)


# ---------------------------------------------------------------------------- options
@pytest.mark.parametrize("command", [("run",), ("demo",), ("bench",)])
def test_trial_option_flags_are_the_declarations(command):
    """Each option's flag, absent None: the ``--protocol``'s preset gives its value."""
    flags = _flags(COMMANDS[command])
    for o in OPTIONS:
        a = flags[o.cli_flag]
        assert (a.dest, a.default, a.help, a.type) == (
            o.name,
            None,
            literal_help(o.describe()),
            o.parse,
        )
    assert not {f for f in flags if f.startswith("--pose") or f.startswith("--clock")} - {
        o.cli_flag for o in OPTIONS
    }


def test_method_flag_and_help_come_from_the_registries():
    from dyngrasp.pipeline.methods import METHODS
    from dyngrasp.prediction.factory import PREDICTOR_NAMES

    run = _flags(COMMANDS[("run",)])
    assert run["--method"].type == METHOD.parse and run["--method"].default == METHOD.default
    assert all(m in run["--method"].help for m in METHODS)
    assert all(p in run["--predictor"].help for p in PREDICTOR_NAMES)
    sweep = _flags(COMMANDS[("bench",)])["--method"]
    assert sweep.default == "all" and all(m in sweep.help for m in METHODS)


@pytest.mark.parametrize("name", ["speed_scale", "task_layout", "protocol"])
def test_tasks_sampling_flags_are_the_options(name):
    o = option(name)
    a = _flags(COMMANDS[("tasks",)])[o.cli_flag]
    assert (a.dest, a.default, a.help, a.type) == (
        o.name,
        None,
        literal_help(o.describe()),
        o.parse,
    )


@pytest.mark.parametrize("words", sorted(COMMANDS), ids=" ".join)
def test_every_command_prints_its_help(words):
    """``--help`` of every command formats (a literal ``%`` in an option's help once
    made argparse raise instead of printing)."""
    p = COMMANDS[words]
    text = p.format_help()
    assert p.prog in text
    for a in p._actions:
        if a.help and a.option_strings:
            assert a.option_strings[-1] in text


def test_an_option_help_with_a_percent_prints_as_written():
    from dyngrasp.cli.common import add_option
    from dyngrasp.options import Option

    o = Option("share", float, 0.5, "a 5% share of the work", low=0.0, high=1.0)
    p = argparse.ArgumentParser(prog="t")
    add_option(p, o)
    assert "a 5% share of the work" in " ".join(p.format_help().split())
    assert p._get_formatter()._expand_help(_flags(p)["--share"]) == o.describe()


@pytest.mark.parametrize(
    ("argv", "layout"),
    [
        ([], "all-around"),
        (["--protocol", "paper"], "original"),
        (["--protocol", "paper", "--task-layout", "all-around"], "all-around"),
    ],
)
def test_tasks_take_the_layout_of_their_protocol(tmp_path, argv, layout):
    out = tmp_path / "t.jsonl"
    base = ["tasks", "--robot", "ur5", "--scenario", "linear", "--object", "cube", "--n", "6"]
    assert main([*base, "--out", str(out), *argv]) in (0, None)
    expected = [sample_task("ur5", "linear", "cube", k, 0, 1.0, layout) for k in range(6)]
    assert read_tasks(out) == expected


def test_run_options_follow_the_protocol_and_the_flags_over_it():
    from dyngrasp.cli.common import option_values

    p = build_parser()
    values = option_values(p.parse_args(["run", "--protocol", "paper", "--cangrasp", "grasp"]))
    assert values["protocol"] == "paper" and values["arm_limits"] == "original"
    assert values["cangrasp"] == "grasp"
    assert option_values(p.parse_args(["run"]))["arm_limits"] == "rated"


def test_every_command_takes_json():
    for path, p in COMMANDS.items():
        assert "--json" in _flags(p), path


# ---------------------------------------------------------------------------- --robot all
def _lacking(needs: set[str], objects: list[str] | None = None) -> dict[str, list[str]]:
    """The registered robots lacking shipped ``needs`` for ``objects`` (default all)."""
    objects = object_names() if objects is None else objects
    return {r: m for r in robot_names() if (m := missing_artifacts(r, needs, objects))}


def test_robot_all_is_the_registry():
    assert robots_arg("all") == robot_names()
    assert len(robot_names()) >= 3  # ur5, mico, panda


def _no_sweep(monkeypatch) -> dict:
    import dyngrasp.bench.runner as runner

    got: dict = {}

    def fake(grid, db, **kw):
        got["grid"], got["kw"] = grid, kw
        return {**runner.SweepStats(total=len(grid), skipped=0).as_dict(), "rows": 0}

    monkeypatch.setattr(runner, "run_sweep", fake)
    return got


def _sweep_argv(tmp_path, *more: str) -> list[str]:
    return ["bench", "--trials", "1", "--object", "cube", "--db", str(tmp_path / "r.sqlite"), *more]


def test_sweep_robot_all_without_artifacts_is_every_robot_trials_can_run(
    tmp_path, monkeypatch, capsys
):
    from dyngrasp.cli.common import unsimulable

    runnable = [r for r in robot_names() if not unsimulable(r)]
    got = _no_sweep(monkeypatch)
    assert main(_sweep_argv(tmp_path, "--robot", "all", "--method", "simple", "--json")) == 0
    assert [s.task["robot"] for s in got["grid"]] == runnable
    cap = capsys.readouterr()
    assert json.loads(cap.out)["total"] == len(runnable)
    assert all(
        f"{r}, which lacks a collision model" in cap.err for r in robot_names() if r not in runnable
    )


def test_sweep_robot_all_names_the_robots_lacking_artifacts(
    bare_robot, tmp_path, monkeypatch, capsys
):
    lacking = _lacking({"grasps", "reachability", "motion-aware"}, ["cube"])
    assert bare_robot in lacking
    assert not {"ur5", "mico", "panda"} & set(lacking)  # shipped
    got = _no_sweep(monkeypatch)
    assert main(_sweep_argv(tmp_path, "--robot", "all", "--method", "rm", "--json")) == 0
    kept = [r for r in robot_names() if r not in lacking]
    assert [s.task["robot"] for s in got["grid"]] == kept
    err = capsys.readouterr().err
    for r in lacking:
        assert f"{r}, which lacks" in err


def test_sweep_of_a_robot_lacking_artifacts_says_so(bare_robot, tmp_path, monkeypatch, capsys):
    robot = bare_robot
    assert robot in _lacking({"reachability"})
    _no_sweep(monkeypatch)
    assert main(_sweep_argv(tmp_path, "--robot", robot, "--method", "reach")) == 2
    err = _one_line(capsys)
    assert f"{robot} lacks" in err and f"dyngrasp build all --robot {robot}" in err
    assert main(["bench", "reachability", "--robot", robot]) == 2
    assert "reachability map" in _one_line(capsys)


def test_sweep_trial_ids_are_those_of_build_grid(tmp_path, monkeypatch):
    from dyngrasp.bench.runner import build_grid
    from dyngrasp.options import defaults

    got = _no_sweep(monkeypatch)
    argv = _sweep_argv(tmp_path, "--method", "simple", "--objects", "primitive", "--json")
    assert main(argv) == 0
    [spec] = got["grid"]
    options = {**defaults(), "object_kind": "primitive"}
    [expected] = build_grid(["ur5"], ["linear"], ["simple"], ["cube"], 1, options=options)
    assert spec.tid == expected.tid == "6b11c45e89d8302de75c"  # the id 0.5.0's CLI gave


def test_part_benchmark_robot_all(bare_robot, monkeypatch, capsys):
    import dyngrasp.planning.bench as pb
    import dyngrasp.reachability.bench as rb

    monkeypatch.setattr(pb, "bench_planning", lambda r, problems, seed: {"robot": r, "n": problems})
    monkeypatch.setattr(rb, "bench_reachability", lambda r, seed: {"robot": r})
    assert main(["bench", "planning", "--robot", "all", "--problems", "3"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert list(out) == robot_names() and out["panda"] == {"robot": "panda", "n": 3}
    assert main(["bench", "reachability", "--robot", "all"]) == 0
    cap = capsys.readouterr()
    lacking = _lacking({"reachability"})
    assert bare_robot in lacking
    assert list(json.loads(cap.out)) == [r for r in robot_names() if r not in lacking]
    assert all(r in cap.err for r in lacking)
    assert main(["bench", "planning", "--robot", "mico"]) == 0
    assert json.loads(capsys.readouterr().out) == {"robot": "mico", "n": 200}


def test_build_robot_all_is_the_registry(monkeypatch, capsys):
    import dyngrasp.grasps.build as gb

    seen = []
    monkeypatch.setattr(gb, "build_grasps", lambda r, o, quick, workers: seen.append((r, o)))
    assert main(["build", "grasps", "--object", "cube", "--quick"]) == 0
    assert seen == [(r, "cube") for r in robot_names()]
    json.loads(capsys.readouterr().out)


# ---------------------------------------------------------------------------- --json
class _Result:
    success, failure_reason, grasp_time_s = True, None, 1.5

    def __init__(self, task):
        self.task = task

    def to_dict(self):
        return {"task": self.task.to_dict(), "success": True}


def _fake_work(monkeypatch) -> dict:
    """Replace every slow function a command reaches; returns what they were given."""
    import dyngrasp.bench.report as report
    import dyngrasp.pipeline.trial as trial
    import dyngrasp.planning.bench as pb
    import dyngrasp.prediction.bench as predb
    import dyngrasp.prediction.train_lstm as lstm
    import dyngrasp.quality.bench as qbench
    import dyngrasp.quality.build as qbuild
    import dyngrasp.reachability.bench as rbench
    import dyngrasp.reachability.build as rbuild
    import dyngrasp.reachability.plot as rplot

    seen: dict = {}

    def run_trial(task, opts, wall_limit_s=None, observers=(), gui=False):
        seen["task"], seen["opts"], seen["wall_limit_s"] = task, opts, wall_limit_s
        return _Result(task)

    def serve(rec, host, port, ready=None, stop=None, t=0.0):
        seen["serve"] = (host, port, t)
        ready(f"http://{host}:{port}/")

    import types

    import dyngrasp.sim.recording as recording
    import dyngrasp.viewer as viewer

    monkeypatch.setattr(viewer, "serve", serve)
    monkeypatch.setattr(recording, "load_recording", lambda p: types.SimpleNamespace(duration_s=9))

    monkeypatch.setattr(trial, "run_trial", run_trial)
    monkeypatch.setattr(trial, "write_result", lambda path, result: None)
    monkeypatch.setattr(pb, "bench_planning", lambda r, problems, seed: {"robot": r})
    monkeypatch.setattr(predb, "bench_prediction", lambda noise_mm, png, seed: {"kf": {}})
    monkeypatch.setattr(rbench, "bench_reachability", lambda r, seed: {"robot": r})
    monkeypatch.setattr(qbench, "bench_motion_aware", lambda r: {"robot": r})
    monkeypatch.setattr(rbuild, "build_reachability", lambda r, quick: {"cells": 1})
    monkeypatch.setattr(qbuild, "build_motion_aware", lambda r, o, **kw: {"n": 1})
    monkeypatch.setattr(lstm, "build_predictor", lambda quick: {"configs": []})
    monkeypatch.setattr(report, "write_report", lambda db, out: ({"dyngrasp": {}}, []))
    row = {"robot": "ur5", "scenario": "linear", "object": "cube", "method": "rm", "seed": 1}
    row |= {"success": True, "failure_reason": None, "grasp_time_s": 5.0}
    row |= {"sim_time_s": 9.0, "wall_s": 1.0}
    monkeypatch.setattr(report, "load_rows", lambda db: [row])
    monkeypatch.setattr(rplot, "plot_reachability", lambda robot, png: None)
    _no_sweep(monkeypatch)
    import dyngrasp.grasps.build as gb

    monkeypatch.setattr(gb, "build_grasps", lambda r, o, quick, workers: {"grasps": 1})
    return seen


def _json_argv(tmp_path) -> dict[tuple[str, ...], list[str]]:
    t = str(tmp_path)
    return {
        ("robot", "urdf"): ["robot", "urdf", "--robot", "mico", "--out", f"{t}/m.urdf"],
        ("robot", "info"): ["robot", "info", "--robot", "ur5"],
        ("robot", "add"): [
            "robot",
            "add",
            "arm",
            "--urdf",
            f"{t}/m.urdf",  # written by robot urdf, before
            "--arm-joints",
            *(f"m1n6s200_joint_{i}" for i in range(1, 7)),
            "--gripper-joints",
            "left_finger_joint,right_finger_joint",
            "--tcp-link",
            "tcp",
            "--home",
            *"4.80469 2.92482 1.002 4.20319 1.4458 1.3233".split(),
        ],
        ("robot", "remove"): ["robot", "remove", "arm"],
        ("objects",): ["objects"],
        ("object", "add"): ["object", "add", "thing", "--mesh", f"{t}/bracket.obj"],
        ("object", "remove"): ["object", "remove", "thing"],
        ("tasks",): [
            "tasks",
            "--robot",
            "ur5",
            "--scenario",
            "linear",
            "--object",
            "cube",
            "--n",
            "2",
            "--out",
            f"{t}/t.jsonl",
        ],
        ("run",): ["run", "--method", "simple", "--task-index", "1"],
        ("demo",): ["demo", "--out", f"{t}/demo"],
        ("bench",): ["bench", "--method", "simple", "--trials", "1", "--db", f"{t}/r.sqlite"],
        ("bench", "planning"): ["bench", "planning", "--robot", "ur5"],
        ("bench", "prediction"): ["bench", "prediction"],
        ("bench", "reachability"): ["bench", "reachability", "--robot", "mico"],
        ("bench", "motion-aware"): ["bench", "motion-aware", "--robot", "ur5"],
        ("report",): ["report", "--db", f"{t}/r.sqlite", "--out", f"{t}/rep"],
        ("compare",): ["compare", "--old", f"{t}/r.sqlite", "--new", f"{t}/r2.sqlite"],
        ("build", "all"): ["build", "all", "--robot", "ur5", "--object", "cube"],  # all shipped
        ("build", "grasps"): ["build", "grasps", "--robot", "ur5", "--object", "cube"],
        ("build", "reachability"): ["build", "reachability", "--robot", "ur5"],
        ("build", "motion-aware"): ["build", "motion-aware", "--robot", "ur5", "--object", "cube"],
        ("build", "predictor"): ["build", "predictor", "--quick"],
        ("grasps", "show"): ["grasps", "show", "--robot", "ur5", "--object", "cube"],
        ("reachability", "plot"): ["reachability", "plot", "--robot", "ur5", "--png", f"{t}/r.png"],
        ("view",): ["view", f"{t}/t.dgrec.npz", "--port", "8099", "--time-s", "2"],
    }


def test_json_on_every_command_is_json(tmp_path, monkeypatch, capsys):
    from test_user_objects import write_bracket

    _fake_work(monkeypatch)
    monkeypatch.setenv("DYNGRASP_DATA", str(tmp_path / "data"))
    write_bracket(tmp_path / "bracket.obj")
    argvs = _json_argv(tmp_path)
    assert set(argvs) == set(COMMANDS)
    for path, argv in argvs.items():
        assert main([*argv, "--json"]) == 0, path
        out = capsys.readouterr().out
        assert isinstance(json.loads(out), dict | list), path
    urdf, png = f"{tmp_path}/m.urdf", f"{tmp_path}/r.png"
    out = _run(["robot", "urdf", "--robot", "mico", "--out", urdf, "--json"], capsys)
    assert json.loads(out) == {"out": urdf}
    out = _run(["reachability", "plot", "--robot", "ur5", "--png", png, "--json"], capsys)
    assert json.loads(out) == {"png": png}


def _run(argv, capsys) -> str:
    assert main(argv) == 0
    return capsys.readouterr().out


def test_path_commands_print_the_path_without_json(tmp_path, capsys):
    out = _run(["robot", "urdf", "--robot", "ur5", "--out", f"{tmp_path}/u.urdf"], capsys)
    assert out.strip() == f"{tmp_path}/u.urdf" and (tmp_path / "u.urdf").stat().st_size > 0


# ---------------------------------------------------------------------------- run --task-index
def _task_file(tmp_path, capsys, *more: str) -> str:
    f = str(tmp_path / "t.jsonl")
    argv = ["tasks", "--robot", "mico", "--scenario", "circular", "--object", "cube", "--n", "4"]
    _run([*argv, *more, "--out", f], capsys)
    return f


def test_run_task_index_is_the_task_file_line(tmp_path, monkeypatch, capsys):
    f = _task_file(tmp_path, capsys, "--seed", "7", "--speed-scale", "1.5")
    lines = read_tasks(f)
    seen = _fake_work(monkeypatch)
    base = ["run", "--robot", "mico", "--scenario", "circular", "--object", "cube", "--seed", "7"]
    for k in (0, 3):
        assert main([*base, "--speed-scale", "1.5", "--task-index", str(k), "--json"]) == 0
        assert seen["task"] == lines[k]
        assert main(["run", "--task-file", f, "--task-index", str(k), "--json"]) == 0
        assert seen["task"] == lines[k]
    capsys.readouterr()
    assert lines[0] != lines[3]
    assert main([*base, "--task-index", "3", "--json"]) == 0  # another speed scale
    assert seen["task"] != lines[3]
    assert main(["run", "--task-file", f, "--task-index", "4"]) == 2
    assert "out of range" in _one_line(capsys)


def test_run_samples_only_the_task_it_runs(monkeypatch, capsys):
    import dyngrasp.motions as motions

    calls = []

    def counting(*args):
        calls.append(args)
        return sample_task(*args)

    monkeypatch.setattr(motions, "sample_task", counting)
    monkeypatch.setattr(motions, "sample_tasks", None)  # would fail if called
    seen = _fake_work(monkeypatch)
    assert main(["run", "--object", "cube", "--task-index", str(MAX_COUNT - 1), "--json"]) == 0
    assert calls == [("ur5", "linear", "cube", MAX_COUNT - 1, 0, 1.0, "all-around")]
    assert seen["task"] == sample_task("ur5", "linear", "cube", MAX_COUNT - 1, 0)
    json.loads(capsys.readouterr().out)


def test_demo_takes_the_ur5_linear_task_of_its_flags(tmp_path, monkeypatch, capsys):
    seen = _fake_work(monkeypatch)
    argv = ["demo", "--object", "cube", "--task-index", "2", "--seed", "4", "--out", str(tmp_path)]
    assert main([*argv, "--speed-scale", "2", "--method", "simple", "--json"]) == 0
    assert seen["task"] == sample_task("ur5", "linear", "cube", 2, 4, 2.0)
    assert seen["opts"].method == "simple" and seen["opts"].video == str(tmp_path / "demo.mp4")
    assert json.loads(capsys.readouterr().out)["success"] is True


def test_a_real_run_of_a_task_file_line(tmp_path, capsys):
    f = _task_file(tmp_path, capsys)
    argv = ["run", "--task-file", f, "--task-index", "2", "--method", "simple"]
    out = json.loads(_run([*argv, "--objects", "primitive", "--json"], capsys))
    line = read_tasks(f)[2]
    assert (out["robot"], out["object"], out["seed"]) == ("mico", "cube", line.seed)
    assert out["theta_deg"] == pytest.approx(line.theta_deg)
    assert out["method"] == "simple"


def test_a_missing_motion_model_of_the_executed_approach_is_named_before_the_trial(
    capsys, monkeypatch, tmp_path
):
    import dyngrasp.quality.model as qm

    real = qm.weights_path

    def nowhere(robot, obj, directory=None, protocol="paper"):
        return real(robot, obj, tmp_path if protocol == "dyngrasp" else directory, protocol)

    monkeypatch.setattr(qm, "weights_path", nowhere)  # no dyngrasp model anywhere
    argv = ["run", "--robot", "ur5", "--object", "cube", "--method", "rm"]
    assert _exit([*argv, "--motion-model", "dyngrasp"]) == 2
    err = _one_line(capsys)
    assert "dyngrasp motion-aware models" in err and "--data-protocol dyngrasp" in err
