"""``dyngrasp tasks``: sample trial tasks into a ``.jsonl`` task file."""

from __future__ import annotations

from dyngrasp.cli.common import (
    MAX_COUNT,
    add_json,
    add_option,
    check_writable,
    count,
    objects_arg,
    option_values,
    print_result,
    seed,
)
from dyngrasp.options import option


def cmd_tasks(a) -> None:
    """Sample ``--n`` tasks per object (index-major, as :func:`dyngrasp.motions.sample_tasks`)
    and write them; with ``--plot``, also draw their paths from above."""
    from dyngrasp.motions import plot_tasks, sample_tasks, write_tasks

    objs = objects_arg(a.object)
    check_writable(a.out)
    if a.plot:
        check_writable(a.plot, "--plot")
    values = option_values(a)
    tasks = sample_tasks(
        a.robot, a.scenario, objs, a.n, a.seed, values["speed_scale"], values["task_layout"]
    )
    write_tasks(a.out, tasks)
    if a.plot:
        plot_tasks(tasks, a.plot)
    print_result(
        {"tasks": len(tasks), "out": a.out, "plot": a.plot},
        a.json,
        f"wrote {len(tasks)} tasks to {a.out}" + (f", plot {a.plot}" if a.plot else ""),
    )


def register(sub, robots: str) -> None:
    """Add ``tasks`` to the subcommands ``sub``."""
    t = sub.add_parser("tasks", help="sample trial tasks into a .jsonl file")
    t.add_argument("--robot", required=True, help=f"one of {robots}")
    t.add_argument("--scenario", required=True, help="a scenario name")
    t.add_argument("--object", required=True, help="an object, a comma list, or all")
    t.add_argument(
        "--n", type=count, required=True, help=f"tasks per object (at most {MAX_COUNT:,})"
    )
    t.add_argument("--seed", type=seed, default=0, help="the sampling seed; default 0")
    for name in ("speed_scale", "task_layout", "protocol"):
        add_option(t, option(name))
    t.add_argument("--out", required=True, help="the task file to write")
    t.add_argument("--plot", help="also draw the paths from above into this PNG")
    add_json(t)
    t.set_defaults(fn=cmd_tasks)
