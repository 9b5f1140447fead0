"""``dyngrasp build all``: every artifact a robot needs for its objects, in dependency
order, resumable (:mod:`dyngrasp.build_all`; into the user's artifacts).

``dyngrasp build grasps|reachability|motion-aware|predictor``: build one shipped artifact
(written inside the package; ``--quick``: a small build into a temporary directory, for
tests). Each prints its build statistics as JSON.

``--robot all`` is every registered robot; the motion-aware models, which are trained on
a robot's grasp databases, are built for every one that has them (the others are named on
stderr).
"""

from __future__ import annotations

from dyngrasp.cli.common import (
    add_json,
    missing_artifacts,
    objects_arg,
    positive_int,
    print_result,
    robot_arg,
    robots_arg,
    robots_with_artifacts,
)
from dyngrasp.quality.model import MODEL_PROTOCOLS


def cmd_all(a) -> None:
    """Every artifact of ``--robot`` for ``--object`` (:func:`dyngrasp.build_all.build_all`)."""
    from dyngrasp.build_all import build_all

    robot = robot_arg(a.robot)
    objects = objects_arg(a.object)
    print_result(build_all(robot, objects, a.quick, a.ship, a.workers), True)


def cmd_grasps(a) -> None:
    """The grasp databases of ``--object`` for ``--robot``."""
    from dyngrasp.grasps.build import build_grasps

    objects = objects_arg(a.object)
    out = {
        f"{r}/{o}": build_grasps(r, o, quick=a.quick, workers=a.workers)
        for r in robots_arg(a.robot)
        for o in objects
    }
    print_result(out, True)


def cmd_reachability(a) -> None:
    """The reachability map of ``--robot``."""
    from dyngrasp.reachability.build import build_reachability

    print_result({r: build_reachability(r, quick=a.quick) for r in robots_arg(a.robot)}, True)


def cmd_motion_aware(a) -> None:
    """The motion-aware models of ``--object`` for ``--robot``."""
    from dyngrasp.quality.build import build_motion_aware

    objects = objects_arg(a.object)
    robots = robots_with_artifacts(
        a.robot, lambda r: missing_artifacts(r, {"grasps"}, objects), "build motion-aware"
    )
    out = {
        f"{r}/{o}": build_motion_aware(
            r,
            o,
            quick=a.quick,
            workers=a.workers,
            n_attempts=a.attempts,
            data_protocol=a.data_protocol,
        )
        for r in robots
        for o in objects
    }
    print_result(out, True)


def cmd_predictor(a) -> None:
    """The LSTM predictor's weight sets (needs the ``train`` extra: torch)."""
    from dyngrasp.prediction.train_lstm import build_predictor

    print_result({"predictor": build_predictor(quick=a.quick)}, True)


def register(sub, robots: str) -> None:
    """Add ``build`` and its artifacts to the subcommands ``sub``."""
    b = sub.add_parser("build", help="build an artifact (shipped inside the package)")
    bs = b.add_subparsers(dest="artifact", required=True, metavar="ARTIFACT")

    def artifact(name: str, fn, help_: str):
        p = bs.add_parser(name, help=help_, description=f"Build {help_}.")
        p.set_defaults(fn=fn)
        p.add_argument("--quick", action="store_true", help="a small build, for tests")
        add_json(p, always=True)
        return p

    def robot_flag(p) -> None:
        p.add_argument(
            "--robot", default="all", help=f"a robot ({robots}), a comma list, or all (default)"
        )

    def object_flag(p) -> None:
        p.add_argument("--object", default="all", help="an object, a comma list, or all (default)")

    def workers_flag(p) -> None:
        p.add_argument("--workers", type=positive_int, default=1, help="processes; default 1")

    p = bs.add_parser(
        "all",
        help="every artifact a robot needs, in dependency order (resumable)",
        description="Build the grasp databases, the reachability map and the motion-aware "
        "models of --robot for --object, in dependency order, into the user data directory; "
        "an artifact already there (or shipped) at the level asked is kept, and an "
        "interrupted build resumes. One progress line on stderr estimates the time left.",
    )
    p.set_defaults(fn=cmd_all)
    p.add_argument("--robot", required=True, help=f"one robot ({robots})")
    object_flag(p)
    p.add_argument(
        "--quick", action="store_true", help="a usable first version in minutes (small builds)"
    )
    p.add_argument(
        "--ship",
        action="store_true",
        help="write the full builds of dyngrasp's own robots and objects into the package",
    )
    workers_flag(p)
    add_json(p, always=True)

    p = artifact("grasps", cmd_grasps, "grasp databases")
    robot_flag(p)
    object_flag(p)
    workers_flag(p)

    p = artifact("reachability", cmd_reachability, "reachability maps")
    robot_flag(p)

    p = artifact("motion-aware", cmd_motion_aware, "motion-aware quality models")
    robot_flag(p)
    object_flag(p)
    workers_flag(p)
    p.add_argument(
        "--attempts",
        type=positive_int,
        help="attempts per object and gripper (default 10000, the paper's)",
    )
    p.add_argument(
        "--data-protocol",
        choices=MODEL_PROTOCOLS,
        default=MODEL_PROTOCOLS[0],
        help="whose attempts: paper, the paper's (the hand from the pre-grasp straight to "
        "the grasp while the object moves on; models in data/quality/<robot>), or dyngrasp, "
        "the approach the controller executes with the tracking traces measured in trials "
        "(data/quality/dyngrasp/<robot>)",
    )

    artifact("predictor", cmd_predictor, "the LSTM predictor's weights (needs torch)")
