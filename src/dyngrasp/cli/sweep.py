"""``dyngrasp bench [flags]`` (a resumable sweep of trials into SQLite) and
``dyngrasp report`` (Table I, the per-object breakdown and Fig. 6 of a sweep).

The grid is built by :func:`dyngrasp.bench.runner.build_grid` from every option value by
name (:data:`dyngrasp.options.OPTIONS`), which keeps the trial ids of every stored sweep.
Before running, every (robot, object, method) of the grid is checked for the shipped
artifacts its trials load; ``--robot all`` is every registered robot that has them.
"""

from __future__ import annotations

import os
from pathlib import Path

from dyngrasp.cli.common import (
    MAX_COUNT,
    add_json,
    add_trial_options,
    add_wall_limit,
    check_out_dir,
    check_readable,
    check_writable,
    count,
    method_needs,
    missing_artifacts,
    names_arg,
    note,
    objects_arg,
    option_values,
    positive_int,
    print_result,
    robots_arg,
    robots_with_artifacts,
    scenarios_arg,
    unsimulable,
)
from dyngrasp.errors import DyngraspError
from dyngrasp.options import METHOD, complete


def _check_grid(grid) -> None:
    """DyngraspError naming the first robot of ``grid`` (from a task file or named) that
    trials cannot run (:func:`~dyngrasp.cli.common.unsimulable`) or that lacks an
    artifact its trials load."""
    needs: dict[tuple[str, str], set[str]] = {}
    objects: dict[tuple[str, str], set[str]] = {}
    for spec in grid:
        key = (spec.task["robot"], complete(spec.options)["motion_model"])
        needs.setdefault(key, set()).update(method_needs(spec.method))
        objects.setdefault(key, set()).add(spec.task["object"])
    for (r, model), need in needs.items():
        missing = unsimulable(r) + missing_artifacts(r, need, sorted(objects[(r, model)]), model)
        if missing:
            raise DyngraspError(f"{r} lacks what the sweep's trials load: {'; '.join(missing)}")


#: The sweep's selector flags and their defaults (``--method``'s is ``all``); with
#: ``--task-file`` the file's lines name them, and a flag given that says otherwise is
#: refused.
SELECTORS = {"robot": "ur5", "scenario": "linear", "object": "all"}
DEFAULT_TRIALS = 100


def _check_task_file(a) -> None:
    """DyngraspError if ``--task-file`` is empty, or if a selector flag given
    (``--robot``, ``--scenario``, ``--object``, ``--trials``) says otherwise than its
    lines."""
    from dyngrasp.motions import read_tasks

    tasks = read_tasks(a.task_file)
    if not tasks:
        raise DyngraspError(
            f"task file {a.task_file} has no tasks: write some with `dyngrasp tasks`"
        )
    if a.trials is not None:
        raise DyngraspError(
            f"--trials does nothing with --task-file {a.task_file}: it runs every line once "
            "(drop --trials)"
        )
    choose = {"robot": robots_arg, "scenario": scenarios_arg, "object": objects_arg}
    for name, names in choose.items():
        given = getattr(a, name)
        if given is None:
            continue
        allowed = names(given)
        for k, t in enumerate(tasks):
            if getattr(t, name) not in allowed:
                raise DyngraspError(
                    f"--{name} {given} conflicts with --task-file {a.task_file}: its line "
                    f"{k + 1} is {name} {getattr(t, name)} (drop --{name})"
                )


def cmd_sweep(a) -> None:
    """Build the grid and run its unfinished trials into ``--db``."""
    from dyngrasp.bench.runner import build_grid, run_sweep
    from dyngrasp.pipeline.methods import TABLE1_METHODS

    check_writable(a.db, "--db")
    if a.record_dir:
        check_out_dir(a.record_dir, "--record-dir")
    elif a.record_which is not None:
        raise DyngraspError(
            f"--record-which {a.record_which} does nothing without --record-dir: give the "
            "directory the recordings go into (or drop --record-which)"
        )
    methods = names_arg(a.method, METHOD.names(), "method", TABLE1_METHODS)
    options = option_values(a)
    if a.task_file:
        check_readable(a.task_file, "--task-file", "task file")
        _check_task_file(a)
        robots, scenarios, objects, trials = [], [], [], 0  # the file's lines name them
    else:
        robot, scenario, object_ = (
            SELECTORS[k] if getattr(a, k) is None else getattr(a, k) for k in SELECTORS
        )
        objects = objects_arg(object_)
        scenarios = scenarios_arg(scenario)
        trials = DEFAULT_TRIALS if a.trials is None else a.trials
        needs = set().union(*(method_needs(m) for m in methods))
        robots = robots_with_artifacts(
            robot,
            lambda r: (
                unsimulable(r) + missing_artifacts(r, needs, objects, options["motion_model"])
            ),
            "this sweep",
        )
    grid = build_grid(
        robots, scenarios, methods, objects, trials, options=options, task_file=a.task_file
    )
    if not grid:
        raise DyngraspError("the sweep selects no trials: name at least one robot and object")
    _check_grid(grid)
    if a.record_dir:
        from dyngrasp.bench.runner import RECORD_WHICH, with_recordings

        Path(a.record_dir).mkdir(parents=True, exist_ok=True)
        grid = with_recordings(grid, a.record_dir, a.record_which or RECORD_WHICH[0])
    workers = a.workers
    cpus = os.cpu_count() or 1
    if a.backend == "local" and workers > cpus:
        note(f"--workers {workers} is more than the {cpus} CPUs: running {cpus} workers")
        workers = cpus
    stats = run_sweep(
        grid,
        a.db,
        workers=workers,
        backend=a.backend,
        address=a.address,
        quiet=a.json,
        rerun_failures=a.rerun_failures,
        wall_limit_s=a.wall_limit_s,
    )
    command_s = process_age_s()
    if command_s is not None:
        stats["command_wall_s"] = round(command_s, 3)
        stats["sim_to_command_wall"] = stats["sim_s"] / command_s if command_s > 0 else None
    elsewhere = stats.get("claimed_elsewhere") or 0
    text = (
        f"{stats['ran']} trials run, {stats['skipped']} already done, "
        + (f"{elsewhere} left to another sweep on it, " if elsewhere else "")
        + f"{stats['rows']} rows in "
        f"{a.db}; {stats['trials_per_s'] or 0:.2f} trials/s, simulated/wall "
        f"{stats['sim_to_wall'] or 0:.1f}x"
    )
    if command_s is not None:
        text += f" ({stats['sim_to_command_wall'] or 0:.1f}x over the whole command)"
    if stats["ran"]:
        text += "\n" + time_by_part(stats)
    print_result(stats, a.json, text)


def process_age_s() -> float | None:
    """Seconds since this process started (Linux: from /proc), or None where unknown."""
    try:
        ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        uptime = float(Path("/proc/uptime").read_text().split()[0])
    except (OSError, IndexError, ValueError):
        return None
    return uptime - ticks / os.sysconf("SC_CLK_TCK")


def time_by_part(stats: dict) -> str:
    """Where the trials' wall time went, by part, summed over trials (s and % of the
    workers' time), with the time the workers spent outside trials; and a second line,
    the three largest parts and the whole per simulated physics step (us), beside what
    20x real time leaves for a step."""
    parts = dict(stats["parts_s"])
    if stats.get("outside_trials_s") is not None:
        parts["outside trials"] = stats["outside_trials_s"]
    total = sum(parts.values()) or 1.0
    shown = sorted(parts.items(), key=lambda kv: -kv[1])
    line = "time by part (s, summed over workers): " + ", ".join(
        f"{k} {v:.1f} ({100 * v / total:.0f}%)" for k, v in shown
    )
    from dyngrasp.sim.world import TIME_STEP

    steps = (stats.get("sim_s") or 0.0) / TIME_STEP
    if steps <= 0:
        return line
    per_step = {k: 1e6 * v / steps for k, v in shown[:3]}
    return line + (
        f"\nper simulated step of {1e3 * TIME_STEP:.2f} ms (us): "
        + ", ".join(f"{k} {v:.0f}" for k, v in per_step.items())
        + f", all {1e6 * total / steps:.0f} (20x real time leaves {1e6 * TIME_STEP / 20:.0f})"
    )


def cmd_report(a) -> None:
    """Write the report of ``--db`` into ``--out`` (a set of files per protocol, and
    beyond.md); prints the files written, or Table I per protocol with --json."""
    from dyngrasp.bench.report import write_report

    check_out_dir(a.out)
    table, written = write_report(a.db, a.out)
    if written:
        text = f"wrote into {a.out}: " + ", ".join(p.name for p in written)
    else:
        text = f"no rows of a protocol or factor study in {a.db}: nothing written"
    print_result(table, a.json, text)


def cmd_compare(a) -> None:
    """Pair ``--old`` and ``--new`` trial by trial (:mod:`dyngrasp.bench.paired`); print
    the comparison (Markdown, or JSON with --json) and write the Markdown to ``--md``."""
    from dyngrasp.bench.paired import compare, compare_markdown
    from dyngrasp.bench.report import load_rows
    from dyngrasp.files import atomic_write_text

    if Path(a.old).resolve() == Path(a.new).resolve():
        raise DyngraspError(f"--old and --new are the same database {a.old}: give two")
    if a.md:
        check_writable(a.md, "--md")
    result = compare(load_rows(a.old), load_rows(a.new))
    text = compare_markdown(result, a.old_label, a.new_label)
    if a.md:
        atomic_write_text(Path(a.md), text)
    print_result(result, a.json, text.rstrip("\n"))


def register(sub, robots: str, parts: list[str]) -> None:
    """Add ``bench`` (the sweep) to the subcommands ``sub``; ``parts``: the part
    benchmarks' names, for help."""
    k = sub.add_parser(
        "bench",
        help="a resumable sweep of trials into SQLite",
        description="A sweep of trials into SQLite, one row per trial; a rerun skips the "
        "finished ones. The part benchmarks are their own commands: "
        + ", ".join(f"`dyngrasp bench {p}`" for p in parts)
        + ".",
    )
    k.add_argument(
        "--robot",
        help=f"a robot ({robots}), a comma list, or all: every registered robot that has "
        "the shipped artifacts the methods load (the others are named on stderr); "
        f"default {SELECTORS['robot']}",
    )
    k.add_argument(
        "--scenario",
        help=f"a scenario, a comma list, or all; default {SELECTORS['scenario']}",
    )
    k.add_argument(
        METHOD.cli_flag,
        default="all",
        help=f"{METHOD.help}: one of {', '.join(METHOD.names())}, a comma list, or all "
        "(the methods of Table I); default all",
    )
    k.add_argument(
        "--object", help=f"an object, a comma list, or all; default {SELECTORS['object']}"
    )
    k.add_argument(
        "--trials",
        type=count,
        help=f"trials per object (at most {MAX_COUNT:,}); default {DEFAULT_TRIALS}",
    )
    k.add_argument("--db", default="results.sqlite", help="the SQLite results database")
    k.add_argument(
        "--workers",
        type=positive_int,
        default=max(1, os.cpu_count() or 1),
        help="local worker processes, at most the CPU count (more are capped, with a "
        "note); default the CPU count",
    )
    k.add_argument("--backend", default="local", choices=["local", "ray"])
    k.add_argument(
        "--address",
        help="with --backend ray: a Ray cluster, host:port or ray://host:port, checked "
        "reachable first (default: a local instance on 127.0.0.1 only; see the README on "
        "securing a cluster)",
    )
    k.add_argument(
        "--task-file",
        help="run this file's tasks instead (each line once; --robot, --scenario and "
        "--object, if given, must agree with its lines; --trials is refused)",
    )
    add_wall_limit(k, "the trial is recorded as wall_limit and its worker replaced")
    k.add_argument(
        "--rerun-failures",
        action="store_true",
        help="run again the trials recorded as crashed or wall_limit",
    )
    from dyngrasp.bench.runner import RECORD_WHICH

    k.add_argument(
        "--record-dir",
        metavar="DIR",
        help="record the trials into this directory (one file per trial, for `dyngrasp "
        "view`; see --record-which)",
    )
    k.add_argument(
        "--record-which",
        choices=RECORD_WHICH,
        help=f"with --record-dir, keep the recordings of these trials; default {RECORD_WHICH[0]}",
    )
    add_trial_options(k, method=False)
    add_json(k)
    k.set_defaults(fn=cmd_sweep)


def register_report(sub) -> None:
    """Add ``report`` to the subcommands ``sub``."""
    rp = sub.add_parser(
        "report",
        help="Table I, per-object breakdown and Fig. 6 of a sweep, per protocol",
        description="Per protocol P with rows: table1_P.md and .csv (Table I beside the "
        "paper's, both grasp times, the methods' ordering, success by distance), "
        "per_object_P.md, timing_P.md, fig6_P.png; and beyond.md with success_vs_*.png "
        "from the rows whose options depart from their protocol's preset. --json prints "
        "{protocol: {robot: {method: {scenario: {success, grasp_time_s, grasp_time_all_s, "
        "n, version}}}}}.",
    )
    rp.add_argument("--db", required=True, help="the sweep's SQLite database")
    rp.add_argument("--out", default="report", help="the report's directory; default report")
    add_json(rp)
    rp.set_defaults(fn=cmd_report)
    cp = sub.add_parser(
        "compare",
        help="two sweeps on the same task lines, trial by trial (a change's fidelity check)",
        description="Pairs the rows of --old and --new by task line and method; per robot, "
        "scenario and method: successes of each, gained, lost, identical trials and the "
        "grasp-time difference; over all pairs a sign test on gained against lost and "
        "each run's simulated/wall. --json prints {cells: [...], total: {...}}.",
    )
    cp.add_argument("--old", required=True, help="the sweep before the change (SQLite)")
    cp.add_argument("--new", required=True, help="the sweep after the change (SQLite)")
    cp.add_argument("--old-label", default="old", help="the old run's name in the table")
    cp.add_argument("--new-label", default="new", help="the new run's name in the table")
    cp.add_argument("--md", help="also write the Markdown table to this file")
    add_json(cp)
    cp.set_defaults(fn=cmd_compare)
