"""``dyngrasp bench planning|prediction|reachability|motion-aware``: each part's own
benchmark, each with its own flags (the sweep, ``dyngrasp bench [flags]``, is in
:mod:`dyngrasp.cli.sweep`). Every one prints JSON.

With one robot the output is that robot's metrics; with several (a comma list or
``all``), a dict of them by robot. ``--robot all`` is every registered robot for the
planner; for the reachability and motion-aware benchmarks, every one that has the shipped
map or models (the others are named on stderr).
"""

from __future__ import annotations

from dyngrasp.cli.common import (
    add_json,
    check_writable,
    missing_artifacts,
    nonnegative_float,
    positive_float,
    positive_int,
    print_result,
    robots_arg,
    robots_with_artifacts,
    seed,
)
from dyngrasp.errors import DyngraspError


def _by_robot(robots: list[str], fn) -> None:
    out = {r: fn(r) for r in robots}
    print_result(out[robots[0]] if len(robots) == 1 else out, True)


def cmd_planning(a) -> None:
    """The seeded planner and retimer on sampled problems."""
    from dyngrasp.planning.bench import bench_planning

    robots = robots_arg(a.robot)
    _by_robot(robots, lambda r: bench_planning(r, problems=a.problems, seed=a.seed))


def cmd_prediction(a) -> None:
    """The predictors' position errors per motion and horizon (UR5 and Mico tracks), or
    ``--by history``: per history length, ``--horizon-s`` ahead."""
    from dyngrasp.prediction.bench import bench_prediction, bench_prediction_by_history

    if a.by == "history":
        if a.png:
            raise DyngraspError("--png plots the errors by horizon: drop it with --by history")
        result = bench_prediction_by_history(
            noise_mm=a.noise_mm, horizon_s=a.horizon_s, seed=a.seed
        )
        print_result(result, True)
        return
    if a.png:
        check_writable(a.png, "--png")
    print_result(bench_prediction(noise_mm=a.noise_mm, png=a.png, seed=a.seed), True)


def cmd_reachability(a) -> None:
    """The reachability map's accuracy and lookup speed."""
    from dyngrasp.reachability.bench import bench_reachability

    robots = robots_with_artifacts(
        a.robot, lambda r: missing_artifacts(r, {"reachability"}, []), "bench reachability"
    )
    _by_robot(robots, lambda r: bench_reachability(r, seed=a.seed))


def _lacks_models(robot: str) -> list[str]:
    """What the motion-aware benchmark lacks for ``robot``: a model of at least one object
    (it reports the objects without one), and the grasp database of each modelled one."""
    from dyngrasp.objects import object_names

    objects = object_names()
    modelled = [o for o in objects if not missing_artifacts(robot, {"motion-aware"}, [o])]
    if not modelled:
        return missing_artifacts(robot, {"motion-aware"}, objects)
    return missing_artifacts(robot, {"grasps"}, modelled)


def cmd_motion_aware(a) -> None:
    """The motion-aware models' held-out metrics and speed."""
    from dyngrasp.quality.bench import bench_motion_aware

    robots = robots_with_artifacts(a.robot, _lacks_models, "bench motion-aware")
    _by_robot(robots, bench_motion_aware)


PARTS = {
    "planning": cmd_planning,
    "prediction": cmd_prediction,
    "reachability": cmd_reachability,
    "motion-aware": cmd_motion_aware,
}
"""The part benchmarks by name: ``dyngrasp bench <name>``."""


def register(sub, robots: str) -> None:
    """Add each part benchmark to the subcommands ``sub`` as ``"bench <part>"`` (the top
    parser joins ``bench <part>`` into that one word)."""

    def part(name: str, help_: str):
        p = sub.add_parser(f"bench {name}", help=help_, description=PARTS[name].__doc__)
        p.set_defaults(fn=PARTS[name])
        return p

    def robot_flag(p, all_: str) -> None:
        p.add_argument(
            "--robot",
            default="ur5",
            help=f"a robot ({robots}), a comma list, or all: {all_}; default ur5",
        )

    p = part("planning", "benchmark of the planner and retimer")
    robot_flag(p, "every registered robot")
    p.add_argument("--problems", type=positive_int, default=200, help="problems; default 200")
    p.add_argument("--seed", type=seed, default=0, help="default 0")
    add_json(p, always=True)

    p = part("prediction", "benchmark of the motion predictors")
    p.add_argument(
        "--noise-mm",
        type=nonnegative_float,
        default=0.0,
        help="observation noise, std per axis (mm); default 0",
    )
    p.add_argument("--png", help="also plot the errors against the horizon here")
    p.add_argument(
        "--by",
        choices=("horizon", "history"),
        default="horizon",
        help="errors by prediction horizon, or by history length (0.4, 1, 2, 4.8 s) at "
        "--horizon-s; default horizon",
    )
    p.add_argument(
        "--horizon-s",
        type=positive_float,
        default=1.0,
        help="the horizon of --by history (s); default 1",
    )
    p.add_argument("--seed", type=seed, default=0, help="default 0")
    add_json(p, always=True)

    p = part("reachability", "benchmark of the reachability maps")
    robot_flag(p, "every registered robot with a shipped map")
    p.add_argument("--seed", type=seed, default=0, help="default 0")
    add_json(p, always=True)

    p = part("motion-aware", "benchmark of the motion-aware quality models")
    robot_flag(p, "every registered robot with shipped models")
    add_json(p, always=True)
