"""The ``dyngrasp`` command line. Every command prints JSON with ``--json``; bad input gets
one line on stderr naming the problem and the fix, and exit code 2."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from dyngrasp.errors import DyngraspError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        sys.stderr.write(f"dyngrasp: error: {message} (see --help)\n")
        raise SystemExit(2)


def _print(obj, as_json: bool, text: str | None = None) -> None:
    if as_json or text is None:
        print(json.dumps(obj, indent=2))
    else:
        print(text)


def _positive_int(s: str) -> int:
    v = int(s)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {s}")
    return v


def _positive_float(s: str) -> float:
    v = float(s)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {s}")
    return v


def _nonnegative_float(s: str) -> float:
    v = float(s)
    if not v >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {s}")
    return v


def _probability(s: str) -> float:
    v = float(s)
    if not 0 <= v < 1:
        raise argparse.ArgumentTypeError(f"must be a probability in [0, 1), got {s}")
    return v


# ---------------------------------------------------------------------------- robot
def cmd_robot(a) -> None:
    from dyngrasp.robots import get_robot, robot_info, write_urdf

    if a.robot_cmd == "urdf":
        _check_writable(a.out)
        write_urdf(a.robot, a.out)
        print(a.out)
    else:
        info = robot_info(get_robot(a.robot))
        text = "\n".join(f"{k}: {v}" for k, v in info.items())
        _print(info, a.json, text)


# ---------------------------------------------------------------------------- objects
def cmd_objects(a) -> None:
    from dyngrasp.objects import OBJECTS

    rows = [
        {"name": o.name, "extents_m": list(o.extents), "mass_kg": o.mass, "ycb": o.ycb}
        for o in OBJECTS.values()
    ]
    text = "\n".join(
        f"{r['name']:16s} {' x '.join(f'{e:.3f}' for e in r['extents_m'])} m  {r['mass_kg']} kg"
        for r in rows
    )
    _print(rows, a.json, text)


# ---------------------------------------------------------------------------- tasks
def _objects_arg(name: str) -> list[str]:
    from dyngrasp.objects import get_object, object_names

    if name == "all":
        return object_names()
    get_object(name)
    return [name]


def cmd_tasks(a) -> None:
    from dyngrasp.motions import plot_tasks, sample_tasks, write_tasks

    objs = _objects_arg(a.object)
    _check_writable(a.out)
    if a.plot:
        _check_writable(a.plot)
    tasks = sample_tasks(a.robot, a.scenario, objs, a.n, a.seed, speed_scale=a.speed_scale)
    write_tasks(a.out, tasks)
    if a.plot:
        plot_tasks(tasks, a.plot)
    _print(
        {"tasks": len(tasks), "out": a.out, "plot": a.plot},
        a.json,
        f"wrote {len(tasks)} tasks to {a.out}" + (f", plot {a.plot}" if a.plot else ""),
    )


# ---------------------------------------------------------------------------- run
def _task_from_args(a):
    from dyngrasp.motions import read_tasks, sample_tasks

    if a.task_file:
        tasks = read_tasks(a.task_file)
        if not 0 <= a.task_index < len(tasks):
            raise DyngraspError(
                f"--task-index {a.task_index} out of range: {a.task_file} has {len(tasks)} tasks"
            )
        return tasks[a.task_index]
    return sample_tasks(a.robot, a.scenario, [a.object], a.seed + 1, 0, a.speed_scale)[a.seed]


def _option_values(a) -> dict:
    """Every trial option's value from the parsed flags."""
    from dyngrasp.options import OPTIONS

    return {o.name: getattr(a, o.name) for o in OPTIONS}


def _options(a, video: str | None):
    from dyngrasp.options import TrialOptions, trial_values

    return TrialOptions(method=a.method, video=video, **trial_values(_option_values(a)))


def cmd_run(a) -> None:
    from dyngrasp.pipeline.methods import get_method
    from dyngrasp.pipeline.trial import run_trial

    get_method(a.method)
    if a.video:
        _check_writable(a.video)
    task = _task_from_args(a)
    result = run_trial(task, _options(a, a.video)).to_dict()
    text = json.dumps(result, indent=2)
    _print(result, a.json, text)


def cmd_demo(a) -> None:
    from dyngrasp.motions import sample_tasks
    from dyngrasp.pipeline.trial import run_trial, write_result

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    task = sample_tasks("ur5", "linear", [a.object], a.seed + 1, 0)[a.seed]
    video = out / "demo.mp4"
    result = run_trial(task, _options(a, str(video)))
    write_result(out / "demo.json", result)
    if a.gif:
        from dyngrasp.sim.video import mp4_to_gif

        mp4_to_gif(video, a.gif)
    summary = {
        "success": result.success,
        "failure_reason": result.failure_reason,
        "grasp_time_s": result.grasp_time_s,
        "video": str(video),
        "result": str(out / "demo.json"),
        "gif": a.gif,
    }
    _print(summary, a.json, "\n".join(f"{k}: {v}" for k, v in summary.items()))


# ---------------------------------------------------------------------------- build
def _robots_arg(name: str) -> list[str]:
    from dyngrasp.robots import get_robot

    if name == "all":
        return ["ur5", "mico"]
    get_robot(name)
    return [name]


def cmd_build(a) -> None:
    out: dict = {}
    if a.artifact == "grasps":
        from dyngrasp.grasps.build import build_grasps

        for r in _robots_arg(a.robot):
            for o in _objects_arg(a.object):
                out[f"{r}/{o}"] = build_grasps(r, o, quick=a.quick, workers=a.workers)
    elif a.artifact == "reachability":
        from dyngrasp.reachability.build import build_reachability

        for r in _robots_arg(a.robot):
            out[r] = build_reachability(r, quick=a.quick)
    elif a.artifact == "motion-aware":
        from dyngrasp.quality.build import build_motion_aware

        for r in _robots_arg(a.robot):
            for o in _objects_arg(a.object):
                out[f"{r}/{o}"] = build_motion_aware(
                    r, o, quick=a.quick, workers=a.workers, n_attempts=a.attempts
                )
    else:
        from dyngrasp.prediction.train_lstm import build_predictor

        out["predictor"] = build_predictor(quick=a.quick)
    _print(out, True)


def cmd_grasps(a) -> None:
    from dyngrasp.grasps.show import grasps_show

    _robots_arg(a.robot)
    _objects_arg(a.object)
    if a.png:
        _check_writable(a.png)
    info = grasps_show(a.robot, a.object, png=a.png)
    text = f"{info['count']} grasps of {a.object} for {a.robot}" + (
        f", drawn in {a.png}" if a.png else ""
    )
    _print(info, a.json, text)


def cmd_reachability(a) -> None:
    from dyngrasp.reachability.plot import plot_reachability

    _robots_arg(a.robot)
    _check_writable(a.png)
    plot_reachability(a.robot, a.png)
    print(a.png)


def _names_arg(name: str, known: list[str], what: str, all_: tuple | None = None) -> list[str]:
    if name == "all":
        return list(all_ or known)
    for n in name.split(","):
        if n not in known:
            raise DyngraspError(f"unknown {what} {n!r}: choose one of {', '.join(known)} or all")
    return name.split(",")


def cmd_sweep(a) -> None:
    from dyngrasp.bench.runner import build_grid, run_sweep
    from dyngrasp.motions import scenario_names
    from dyngrasp.pipeline.methods import METHODS, TABLE1_METHODS

    _check_writable(a.db)
    objects = (
        _objects_arg(a.object)
        if "," not in a.object
        else [o for n in a.object.split(",") for o in _objects_arg(n)]
    )
    grid = build_grid(
        _robots_arg(a.robot),
        _names_arg(a.scenario, scenario_names(), "scenario"),
        _names_arg(a.method, list(METHODS), "method", TABLE1_METHODS),
        objects,
        a.trials,
        options=_option_values(a),
        task_file=a.task_file,
    )
    stats = run_sweep(
        grid,
        a.db,
        workers=a.workers,
        backend=a.backend,
        address=a.address,
        wall_limit_s=a.wall_limit_s,
        quiet=a.json,
        rerun_failures=a.rerun_failures,
    )
    text = (
        f"{stats['ran']} trials run, {stats['skipped']} already done, {stats['rows']} rows in "
        f"{a.db}; {stats['trials_per_s'] or 0:.2f} trials/s, simulated/wall "
        f"{stats['sim_to_wall'] or 0:.1f}x"
    )
    _print(stats, a.json, text)


def cmd_report(a) -> None:
    from dyngrasp.bench.report import report

    table = report(a.db, a.out)
    _print(table, a.json, f"wrote {a.out}/table1.md, table1.csv, per_object.md, fig6.png")


def cmd_bench(a) -> None:
    if a.what is None:
        cmd_sweep(a)
        return
    if a.what == "planning":
        from dyngrasp.planning.bench import bench_planning

        out = {r: bench_planning(r, problems=a.problems, seed=a.seed) for r in _robots_arg(a.robot)}
    elif a.what == "prediction":
        from dyngrasp.prediction.bench import bench_prediction

        if a.png:
            _check_writable(a.png)
        out = bench_prediction(noise_mm=a.noise_mm, png=a.png, seed=a.seed)
        _print(out, True)
        return
    elif a.what == "reachability":
        from dyngrasp.reachability.bench import bench_reachability

        out = {r: bench_reachability(r, seed=a.seed) for r in _robots_arg(a.robot)}
    elif a.what == "motion-aware":
        from dyngrasp.quality.bench import bench_motion_aware

        out = {r: bench_motion_aware(r) for r in _robots_arg(a.robot)}
    else:
        raise DyngraspError(f"unknown benchmark {a.what!r}")
    _print(out[a.robot] if len(out) == 1 else out, True)


def _check_writable(path: str) -> None:
    d = Path(path).expanduser().resolve().parent
    if not d.is_dir():
        raise DyngraspError(f"cannot write {path}: directory {d} does not exist")
    import os

    if not os.access(d, os.W_OK):
        raise DyngraspError(f"cannot write {path}: directory {d} is not writable")


# ---------------------------------------------------------------------------- parser
def _add_trial_options(s: argparse.ArgumentParser) -> None:
    from dyngrasp.options import METHOD

    s.add_argument(
        METHOD.cli_flag, default=METHOD.default, type=METHOD.parse, help=METHOD.describe()
    )
    _add_run_options(s)
    s.add_argument("--json", action="store_true")


def _add_run_options(s: argparse.ArgumentParser) -> None:
    """Every trial option's flag (:data:`dyngrasp.options.OPTIONS`)."""
    from dyngrasp.options import OPTIONS

    for o in OPTIONS:
        s.add_argument(o.cli_flag, dest=o.name, type=o.parse, default=o.default, help=o.describe())


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="dyngrasp", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=_Parser)

    r = sub.add_parser("robot", help="generated robot models")
    rs = r.add_subparsers(dest="robot_cmd", required=True, parser_class=_Parser)
    ru = rs.add_parser("urdf", help="write a robot's URDF")
    ru.add_argument("--robot", required=True)
    ru.add_argument("--out", required=True)
    ri = rs.add_parser("info", help="joint names, limits, TCP, back-off")
    ri.add_argument("--robot", required=True)
    ri.add_argument("--json", action="store_true")
    r.set_defaults(fn=cmd_robot)

    o = sub.add_parser("objects", help="the object registry")
    o.add_argument("--json", action="store_true")
    o.set_defaults(fn=cmd_objects)

    t = sub.add_parser("tasks", help="sample trial tasks into a .jsonl file")
    t.add_argument("--robot", required=True)
    t.add_argument("--scenario", required=True)
    t.add_argument("--object", required=True, help="an object name or all")
    t.add_argument("--n", type=_positive_int, required=True, help="tasks per object")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--speed-scale", type=_positive_float, default=1.0)
    t.add_argument("--out", required=True)
    t.add_argument("--plot", help="also draw the paths from above into this PNG")
    t.add_argument("--json", action="store_true")
    t.set_defaults(fn=cmd_tasks)

    u = sub.add_parser("run", help="run one trial and print its result")
    u.add_argument("--robot", default="ur5")
    u.add_argument("--object", default="mustard_bottle")
    u.add_argument("--scenario", default="linear")
    u.add_argument("--seed", type=int, default=0, help="index of the sampled task (seed 0)")
    u.add_argument("--task-file")
    u.add_argument("--task-index", type=int, default=0)
    u.add_argument("--video")
    _add_trial_options(u)
    u.set_defaults(fn=cmd_run)

    d = sub.add_parser("demo", help="one UR5 linear trial with a video and a summary")
    d.add_argument("--object", default="mustard_bottle")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--out", default="out/demo")
    d.add_argument("--gif", help="also write a small GIF of the video here")
    _add_trial_options(d)
    d.set_defaults(fn=cmd_demo)
    b = sub.add_parser("build", help="build an artifact (shipped inside the package)")
    b.add_argument("artifact", choices=["grasps", "reachability", "motion-aware", "predictor"])
    b.add_argument("--robot", default="all")
    b.add_argument("--object", default="all")
    b.add_argument("--quick", action="store_true", help="a small build, for tests")
    b.add_argument("--workers", type=_positive_int, default=1)
    b.add_argument(
        "--attempts",
        type=_positive_int,
        help="motion-aware: attempts per object and gripper (default 10000, the paper's)",
    )
    b.set_defaults(fn=cmd_build)

    g = sub.add_parser("grasps", help="grasp databases")
    gs = g.add_subparsers(dest="grasps_cmd", required=True, parser_class=_Parser)
    gshow = gs.add_parser("show", help="a database's grasps and their success rates")
    gshow.add_argument("--robot", required=True)
    gshow.add_argument("--object", required=True)
    gshow.add_argument("--png")
    gshow.add_argument("--json", action="store_true")
    g.set_defaults(fn=cmd_grasps)

    m = sub.add_parser("reachability", help="reachability maps")
    ms = m.add_subparsers(dest="reach_cmd", required=True, parser_class=_Parser)
    mp = ms.add_parser("plot", help="an x-y slice of the map")
    mp.add_argument("--robot", required=True)
    mp.add_argument("--png", required=True)
    m.set_defaults(fn=cmd_reachability)

    k = sub.add_parser("bench", help="a sweep of trials into SQLite, or a part's benchmark")
    k.add_argument(
        "what",
        nargs="?",
        choices=["planning", "prediction", "reachability", "motion-aware"],
        help="a part's benchmark; without it, a sweep of trials",
    )
    k.add_argument("--robot", default="ur5", help="ur5, mico or all")
    k.add_argument("--scenario", default="linear", help="a scenario, a comma list, or all")
    k.add_argument("--method", default="all", help="a method, a comma list, or all")
    k.add_argument("--object", default="all", help="an object, a comma list, or all")
    k.add_argument("--trials", type=_positive_int, default=100, help="trials per object")
    k.add_argument("--db", default="results.sqlite")
    k.add_argument("--workers", type=_positive_int, default=max(1, os.cpu_count() or 1))
    k.add_argument("--backend", default="local", choices=["local", "ray"])
    k.add_argument("--address", help="a Ray cluster address (default: a local instance)")
    k.add_argument("--task-file")
    k.add_argument("--wall-limit-s", type=_positive_float, default=600.0)
    k.add_argument(
        "--rerun-failures",
        action="store_true",
        help="run again the trials recorded as crashed or wall_limit",
    )
    _add_run_options(k)
    k.add_argument("--problems", type=_positive_int, default=200)
    k.add_argument("--noise-mm", type=float, default=0.0)
    k.add_argument("--png")
    k.add_argument("--seed", type=int, default=0)
    k.add_argument("--json", action="store_true")
    k.set_defaults(fn=cmd_bench)
    rp = sub.add_parser("report", help="Table I, per-object breakdown and Fig. 6 of a sweep")
    rp.add_argument("--db", required=True)
    rp.add_argument("--out", default="report")
    rp.add_argument("--json", action="store_true")
    rp.set_defaults(fn=cmd_report)
    return ap


def main(argv: list[str] | None = None) -> int:
    import dyngrasp.bullet  # noqa: F401  (imports PyBullet quietly: stdout stays JSON)

    args = build_parser().parse_args(argv)
    try:
        args.fn(args)
    except DyngraspError as e:
        sys.stderr.write(f"dyngrasp: error: {e}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("dyngrasp: interrupted\n")
        return 130
    except BrokenPipeError:
        sys.stderr.close()
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
