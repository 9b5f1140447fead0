"""``dyngrasp robot urdf|info|add|remove``, ``dyngrasp object add|remove`` and
``dyngrasp objects``: what dyngrasp knows by name, and registering the user's own."""

from __future__ import annotations

import math

from dyngrasp.cli.common import (
    add_json,
    check_readable,
    check_writable,
    nonnegative_float,
    positive_float,
    print_result,
    robot_arg,
)


def _names(values: list[str]) -> tuple[str, ...]:
    """Names given as ``a,b`` or ``a b`` (or both)."""
    return tuple(n for v in values for n in v.split(",") if n)


def _numbers(flag: str, values: list[str] | None) -> tuple[float, ...] | None:
    """Finite numbers given as ``1,2`` or ``1 2``; DyngraspError naming ``flag`` else."""
    from dyngrasp.errors import DyngraspError

    if values is None:
        return None
    out = []
    for text in _names(values):
        try:
            v = float(text)
        except ValueError:
            raise DyngraspError(f"{flag}: {text[:40]!r} is not a number") from None
        if not math.isfinite(v):
            raise DyngraspError(f"{flag}: {text[:40]!r} is not a finite number")
        out.append(v)
    return tuple(out)


def cmd_robot_add(a) -> None:
    """Check a URDF and register it as the user's robot ``NAME``."""
    from dyngrasp.robots import builtin_robot_names
    from dyngrasp.robots.user import RobotChoices, add_robot

    check_readable(a.urdf, "--urdf", "URDF")
    choices = RobotChoices(
        arm_joints=_names(a.arm_joints),
        gripper_joints=_names(a.gripper_joints),
        tcp_link=a.tcp_link,
        backoff_m=a.backoff_m,
        home=_numbers("--home", a.home),
        max_acceleration=_numbers("--max-acceleration", a.max_acceleration),
        gripper_force_n=a.gripper_force_n,
        finger_depth_m=a.finger_depth_m,
    )
    record = add_robot(a.name, a.urdf, choices, builtin_robot_names(), a.tasks_as)
    fitted = record["collision_model"]["primitives"]
    text = (
        f"robot {a.name}: {len(choices.arm_joints)} arm joints, TCP {choices.tcp_link}, "
        f"reach {record['reach_m']:.2f} m (conveyor tasks as the {record['tasks_as']}); "
        + (
            f"collision meshes of {len(fitted)} links replaced by "
            f"{sum(map(len, fitted.values()))} fitted primitives; "
            if fitted
            else ""
        )
        + f"build its artifacts with `dyngrasp build all --robot {a.name} --quick`"
    )
    print_result(record, a.json, text)


def cmd_robot_remove(a) -> None:
    """Remove the user's robot ``NAME`` and the artifacts built for it."""
    from dyngrasp.robots.user import remove_robot

    gone = [str(p) for p in remove_robot(a.name)]
    print_result({"removed": gone}, a.json, f"removed robot {a.name} ({len(gone)} files)")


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
    """The objects: dyngrasp's (names, sizes, masses, YCB ids), then the user's (``ycb``
    None, ``user`` True)."""
    from dyngrasp.objects import builtin_object_names, get_object, object_names

    builtin = set(builtin_object_names())
    rows = []
    for name in object_names():
        o = get_object(name)
        rows.append(
            {
                "name": o.name,
                "extents_m": [round(e, 6) for e in o.extents],
                "mass_kg": o.mass,
                "ycb": o.ycb,
                "user": name not in builtin,
            }
        )
    text = "\n".join(
        f"{r['name']:16s} {' x '.join(f'{e:.3f}' for e in r['extents_m'])} m  {r['mass_kg']} kg"
        + ("  (yours)" if r["user"] else "")
        for r in rows
    )
    print_result(rows, a.json, text)


def cmd_object_add(a) -> None:
    """Register a mesh as the user's object ``NAME``."""
    from dyngrasp.objects import builtin_object_names
    from dyngrasp.objects.user import add_object

    check_readable(a.mesh, "--mesh", "mesh file")
    record = add_object(a.name, a.mesh, builtin_object_names(), a.mass_kg, a.scale)
    ext = " x ".join(f"{e:.3f}" for e in record["extents_m"])
    text = (
        f"object {a.name}: {ext} m, {record['mass_kg']:g} kg, centre of mass of its "
        f"{record['centre_of_mass']}, {record['convex_hulls']} convex hulls; build its "
        f"artifacts with `dyngrasp build all --robot ROBOT --object {a.name} --quick`"
    )
    print_result(record, a.json, text)


def cmd_object_remove(a) -> None:
    """Remove the user's object ``NAME`` and the artifacts built for it."""
    from dyngrasp.objects.user import remove_object

    gone = [str(p) for p in remove_object(a.name)]
    print_result({"removed": gone}, a.json, f"removed object {a.name} ({len(gone)} files)")


def _robot_add_parser(rs) -> None:
    from dyngrasp.robots.from_urdf import (
        DEFAULT_ACCELERATION_TIME_S,
        DEFAULT_FINGER_DEPTH_M,
        DEFAULT_GRIPPER_FORCE_N,
    )
    from dyngrasp.robots.user import DEFAULT_BACKOFF_M, PAPER_ROBOTS

    ad = rs.add_parser(
        "add",
        help="check a URDF and register it as your robot",
        description="Check a URDF against dyngrasp's conventions (joints, limits, the TCP "
        "frame: z approach, y closing) and register it in the user data directory, so "
        "every command takes --robot NAME. The URDF is only read.",
    )
    ad.add_argument("name", help="the robot's name (lowercase letters, digits, _)")
    ad.add_argument("--urdf", required=True, help="the robot's URDF file")
    ad.add_argument(
        "--arm-joints", required=True, nargs="+", help="the arm's joints, base to tip (a,b,...)"
    )
    ad.add_argument(
        "--gripper-joints", required=True, nargs="+", help="the two prismatic finger joints"
    )
    ad.add_argument(
        "--tcp-link", required=True, help="the TCP link: between the pads, z approach, y closing"
    )
    ad.add_argument(
        "--backoff-m",
        type=positive_float,
        default=DEFAULT_BACKOFF_M,
        help=f"pre-grasp distance along the approach axis, m; default {DEFAULT_BACKOFF_M}",
    )
    ad.add_argument("--home", nargs="+", help="home configuration, rad or m (default: mid-limits)")
    ad.add_argument(
        "--max-acceleration",
        nargs="+",
        help="joint acceleration limits, rad/s^2 "
        f"(default: velocity limit / {DEFAULT_ACCELERATION_TIME_S:g} s)",
    )
    ad.add_argument(
        "--gripper-force-n",
        type=positive_float,
        help=f"each finger's squeeze force, N (default {DEFAULT_GRIPPER_FORCE_N:g})",
    )
    ad.add_argument(
        "--finger-depth-m",
        type=nonnegative_float,
        help=f"pad length along the approach axis, m (default {DEFAULT_FINGER_DEPTH_M:g})",
    )
    ad.add_argument(
        "--tasks-as",
        choices=PAPER_ROBOTS,
        help="the paper robot whose conveyor speeds and distances its tasks use "
        "(default: the one of nearest reach)",
    )
    add_json(ad)
    ad.set_defaults(fn=cmd_robot_add)
    rm = rs.add_parser("remove", help="remove your robot and the artifacts built for it")
    rm.add_argument("name", help="one of your robots")
    add_json(rm)
    rm.set_defaults(fn=cmd_robot_remove)


def register(sub, robots: str) -> None:
    """Add ``robot``, ``object`` and ``objects`` to the subcommands ``sub``; ``robots``:
    the registered robot names, for help."""
    r = sub.add_parser("robot", help="robot models: dyngrasp's and yours")
    rs = r.add_subparsers(dest="robot_cmd", required=True, metavar="{urdf,info,add,remove}")
    u = rs.add_parser("urdf", help="write a robot's URDF")
    u.add_argument("--robot", required=True, help=f"one of {robots}")
    u.add_argument("--out", required=True, help="the URDF file to write")
    add_json(u)
    u.set_defaults(fn=cmd_robot_urdf)
    i = rs.add_parser("info", help="joint names, limits, TCP, back-off")
    i.add_argument("--robot", required=True, help=f"one of {robots}")
    add_json(i)
    i.set_defaults(fn=cmd_robot_info)
    _robot_add_parser(rs)

    o = sub.add_parser("objects", help="the objects: dyngrasp's and yours")
    add_json(o)
    o.set_defaults(fn=cmd_objects)
    _object_parser(sub)


def _object_parser(sub) -> None:
    from dyngrasp.objects.user import DEFAULT_MASS_KG

    ob = sub.add_parser("object", help="register your own object")
    obs = ob.add_subparsers(dest="object_cmd", required=True, metavar="{add,remove}")
    ad = obs.add_parser(
        "add",
        help="register a mesh as your object",
        description="Register an OBJ or STL mesh (z up: it rests on its lowest point) as an "
        "object: scaled, recentred on its centre of mass and convex-decomposed as the YCB "
        "objects are, in the user data directory. The mesh is only read.",
    )
    ad.add_argument("name", help="the object's name (lowercase letters, digits, _)")
    ad.add_argument("--mesh", required=True, help="the OBJ or STL mesh file")
    ad.add_argument(
        "--mass-kg",
        type=positive_float,
        help=f"the object's mass, kg (default {DEFAULT_MASS_KG}: the original's for every mesh)",
    )
    ad.add_argument(
        "--scale",
        type=positive_float,
        default=1.0,
        help="multiplies the mesh's coordinates into metres (0.001 for millimetres); default 1",
    )
    add_json(ad)
    ad.set_defaults(fn=cmd_object_add)
    rm = obs.add_parser("remove", help="remove your object and the artifacts built for it")
    rm.add_argument("name", help="one of your objects")
    add_json(rm)
    rm.set_defaults(fn=cmd_object_remove)
