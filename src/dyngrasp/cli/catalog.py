"""``dyngrasp robot urdf|info`` and ``dyngrasp objects``: what dyngrasp knows by name."""

from __future__ import annotations

from dyngrasp.cli.common import add_json, check_writable, print_result, robot_arg


def cmd_robot_urdf(a) -> None:
    """Write a robot's generated URDF; prints its path (``{"out": path}`` with --json)."""
    from dyngrasp.robots import write_urdf

    robot_arg(a.robot)
    check_writable(a.out)
    write_urdf(a.robot, a.out)
    print_result({"out": a.out}, a.json, a.out)


def cmd_robot_info(a) -> None:
    """A robot's joints, limits, TCP link and back-off."""
    from dyngrasp.robots import get_robot, robot_info

    info = robot_info(get_robot(a.robot))
    print_result(info, a.json, "\n".join(f"{k}: {v}" for k, v in info.items()))


def cmd_objects(a) -> None:
    """The object registry: names, sizes, masses, YCB ids."""
    from dyngrasp.objects import OBJECTS

    rows = [
        {"name": o.name, "extents_m": list(o.extents), "mass_kg": o.mass, "ycb": o.ycb}
        for o in OBJECTS.values()
    ]
    text = "\n".join(
        f"{r['name']:16s} {' x '.join(f'{e:.3f}' for e in r['extents_m'])} m  {r['mass_kg']} kg"
        for r in rows
    )
    print_result(rows, a.json, text)


def register(sub, robots: str) -> None:
    """Add ``robot`` and ``objects`` to the subcommands ``sub``; ``robots``: the
    registered robot names, for help."""
    r = sub.add_parser("robot", help="generated robot models")
    rs = r.add_subparsers(dest="robot_cmd", required=True, metavar="{urdf,info}")
    u = rs.add_parser("urdf", help="write a robot's URDF")
    u.add_argument("--robot", required=True, help=f"one of {robots}")
    u.add_argument("--out", required=True, help="the URDF file to write")
    add_json(u)
    u.set_defaults(fn=cmd_robot_urdf)
    i = rs.add_parser("info", help="joint names, limits, TCP, back-off")
    i.add_argument("--robot", required=True, help=f"one of {robots}")
    add_json(i)
    i.set_defaults(fn=cmd_robot_info)

    o = sub.add_parser("objects", help="the object registry")
    add_json(o)
    o.set_defaults(fn=cmd_objects)
