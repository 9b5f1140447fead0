"""``dyngrasp grasps show`` and ``dyngrasp reachability plot``: look at a robot's shipped
grasp databases and reachability map."""

from __future__ import annotations

from dyngrasp.cli.common import add_json, check_writable, print_result, robot_arg


def cmd_grasps_show(a) -> None:
    """A database's grasps and their success rates; with ``--png``, drawn."""
    from dyngrasp.grasps.show import grasps_show
    from dyngrasp.objects import get_object

    robot_arg(a.robot)
    get_object(a.object)
    if a.png:
        check_writable(a.png, "--png")
    info = grasps_show(a.robot, a.object, png=a.png)
    text = f"{info['count']} grasps of {a.object} for {a.robot}" + (
        f", drawn in {a.png}" if a.png else ""
    )
    print_result(info, a.json, text)


def cmd_reachability_plot(a) -> None:
    """An x-y slice of a robot's map into ``--png``; prints the path (``{"png": path}``
    with --json)."""
    from dyngrasp.reachability.plot import plot_reachability

    robot_arg(a.robot)
    check_writable(a.png, "--png")
    plot_reachability(a.robot, a.png)
    print_result({"png": a.png}, a.json, a.png)


def register(sub, robots: str) -> None:
    """Add ``grasps show`` and ``reachability plot`` to the subcommands ``sub``."""
    g = sub.add_parser("grasps", help="grasp databases")
    gs = g.add_subparsers(dest="grasps_cmd", required=True, metavar="{show}")
    s = gs.add_parser("show", help="a database's grasps and their success rates")
    s.add_argument("--robot", required=True, help=f"one of {robots}")
    s.add_argument("--object", required=True, help="an object name")
    s.add_argument("--png", help="also draw the grasps into this PNG")
    add_json(s)
    s.set_defaults(fn=cmd_grasps_show)

    m = sub.add_parser("reachability", help="reachability maps")
    ms = m.add_subparsers(dest="reach_cmd", required=True, metavar="{plot}")
    p = ms.add_parser("plot", help="an x-y slice of the map")
    p.add_argument("--robot", required=True, help=f"one of {robots}")
    p.add_argument("--png", required=True, help="the PNG to write")
    add_json(p)
    p.set_defaults(fn=cmd_reachability_plot)
