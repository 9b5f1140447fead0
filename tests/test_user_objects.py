"""``dyngrasp object add``: a mesh registered as an object the way the YCB objects are made
(scaled, faces outward, recentred on its centre of mass, convex-decomposed), listed by
``dyngrasp objects`` and usable by name; the meshes it refuses (one line, exit 2, nothing
written, the input unchanged); and ``object remove``."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from dyngrasp.cli import main
from dyngrasp.objects import get_object, object_names
from dyngrasp.objects.models import object_model
from dyngrasp.objects.user import objects_dir, user_object_names

#: The L-bracket's profile in the x-z plane (m), extruded 0.03 m along y: a 0.06 x 0.01 m
#: foot and a 0.01 x 0.05 m upright.
L_PROFILE = [(0.0, 0.0), (0.06, 0.0), (0.06, 0.05), (0.05, 0.05), (0.05, 0.01), (0.0, 0.01)]
L_WIDTH_M = 0.03


def write_bracket(path: Path, scale: float = 1.0, inward: bool = False) -> Path:
    """Write the L-bracket as an OBJ at ``path`` (coordinates times ``scale``); its faces
    wound inward with ``inward``."""
    w = L_WIDTH_M / 2
    v = [(x, -w, z) for x, z in L_PROFILE] + [(x, w, z) for x, z in L_PROFILE]
    caps = [(0, 4, 1), (0, 5, 4), (1, 3, 2), (1, 4, 3)]
    faces = [f for a, b, c in caps for f in ((a, b, c), (a + 6, c + 6, b + 6))]
    for i in range(6):
        j = (i + 1) % 6
        faces += [(i, j + 6, j), (i, i + 6, j + 6)]
    if inward:
        faces = [(a, c, b) for a, b, c in faces]
    lines = [f"v {x * scale:.9g} {y * scale:.9g} {z * scale:.9g}" for x, y, z in v]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def data(tmp_path, monkeypatch) -> Path:
    d = tmp_path / "data"
    monkeypatch.setenv("DYNGRASP_DATA", str(d))
    return d


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def _snapshot(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_the_bracket_as_written_is_a_closed_outward_solid(tmp_path):
    mesh = trimesh.load(write_bracket(tmp_path / "b.obj"), force="mesh")
    assert mesh.is_watertight and mesh.volume == pytest.approx(0.06 * 0.01 * 0.03 + 4e-4 * 0.03)


@pytest.mark.parametrize("inward", [False, True])
def test_an_added_mesh_is_an_object_like_the_ycb_ones(data, tmp_path, capsys, inward):
    src = write_bracket(tmp_path / "bracket.obj", scale=1000.0, inward=inward)  # millimetres
    before = src.read_bytes()
    argv = ["object", "add", "bracket", "--mesh", str(src), "--scale", "0.001", "--mass-kg", "0.2"]
    assert main([*argv, "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert src.read_bytes() == before
    assert record["normals_turned_outward"] is inward
    assert record["watertight"] and record["centre_of_mass"] == "mesh"
    np.testing.assert_allclose(record["extents_m"], [0.06, 0.03, 0.05], atol=1e-9)
    assert "bracket" in object_names() and user_object_names() == ["bracket"]
    spec = get_object("bracket")
    assert spec.mass == 0.2 and spec.has_mesh and spec.ycb is None
    # Recentred: the centre of mass at the origin, faces outward.
    mesh = trimesh.load(spec.mesh, force="mesh")
    np.testing.assert_allclose(mesh.center_mass, 0.0, atol=1e-9)
    assert mesh.volume > 0
    # The stand-in of axis-aligned parts contains the mesh, and here is exact: two boxes
    # (the foot, the upright), whose volumes add up to the bracket's.
    inside = np.zeros(len(mesh.vertices), bool)
    for part in spec.parts:
        assert part.kind == "box"
        half = 0.5 * np.array(part.size) + 1e-9
        inside |= np.all(np.abs(mesh.vertices - part.offset) <= half, axis=1)
    assert inside.all()
    assert sum(np.prod(p.size) for p in spec.parts) == pytest.approx(mesh.volume)
    # Both models load: the mesh with its convex decomposition, and the stand-in.
    m = object_model("bracket", "mesh")
    assert m.kind == "mesh" and m.extents == pytest.approx((0.06, 0.03, 0.05))
    assert record["convex_hulls"] >= 2
    assert object_model("bracket", "primitive").kind == "primitive"
    # `dyngrasp objects` lists it as the user's.
    assert main(["objects", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["bracket"]["user"] is True and rows["cube"]["user"] is False
    assert main(["object", "remove", "bracket"]) == 0
    assert "bracket" not in object_names() and not (objects_dir() / "bracket").exists()


def _garbage(path: Path) -> Path:
    path.write_bytes(bytes(range(256)) * 7)
    return path


#: (case, how to make the input in a folder, extra flags, expected in the error)
BAD_MESHES = [
    ("format", lambda d: write_bracket(d / "b.ply"), [], "format .ply is not read"),
    ("damaged_stl", lambda d: _garbage(d / "b.stl"), [], "no triangles in it (empty or damaged)"),
    (
        "bad_face",
        lambda d: (d / "b.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n") and d / "b.obj",
        [],
        "cannot be read as OBJ (IndexError",
    ),
    (
        "no_faces",
        lambda d: (d / "b.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n") and d / "b.obj",
        [],
        "no triangles in it",
    ),
    (
        "not_finite",
        lambda d: (
            (d / "b.obj").write_text("v 0 0 nan\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\n")
            and d / "b.obj"
        ),
        [],
        "not finite numbers",
    ),
    (
        "millimetres",
        lambda d: write_bracket(d / "b.obj", scale=1000.0),
        [],
        "is 60 m across at --scale 1: dyngrasp's objects are at most 0.4 m; is it in "
        "millimetres? give --scale 0.001",
    ),
    (
        "flat",
        lambda d: (
            (d / "b.obj").write_text(
                "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0.1 0.1 0\nf 1 2 3\nf 2 4 3\n"
            )
            and d / "b.obj"
        ),
        [],
        "is flat: 0 mm thin",
    ),
    (
        "heavy",
        lambda d: write_bracket(d / "b.obj"),
        ["--mass-kg", "50"],
        "--mass-kg 50: must be in",
    ),
    ("missing", lambda d: d / "none.obj", [], "--mesh"),
    (
        "builtin_name",
        lambda d: write_bracket(d / "b.obj"),
        ["@cube"],
        "one of dyngrasp's own objects",
    ),
]


@pytest.mark.parametrize("case,make,flags,expected", BAD_MESHES, ids=[c[0] for c in BAD_MESHES])
def test_a_bad_mesh_gets_one_line_and_nothing_is_written(
    case, make, flags, expected, data, tmp_path, capsys
):
    folder = tmp_path / "in"
    folder.mkdir()
    path = make(folder)
    inputs = _snapshot(folder)
    name = "thing"
    if flags and flags[0].startswith("@"):
        name, flags = flags[0][1:], flags[1:]
    assert main(["object", "add", name, "--mesh", str(path), *flags]) == 2
    err = _one_line(capsys)
    assert err.startswith("dyngrasp: error: ") and expected in err, err
    assert _snapshot(folder) == inputs
    assert not data.exists() or not any(data.rglob("*.json"))
