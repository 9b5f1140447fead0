import json

import numpy as np
import pytest

from dyngrasp.cli import main
from dyngrasp.errors import DyngraspError
from dyngrasp.objects import OBJECTS, get_object
from dyngrasp.objects.models import canonical_mesh, object_model


def test_registry_has_the_papers_seven_objects_with_real_masses():
    assert set(OBJECTS) == {
        "bleach_cleanser",
        "mustard_bottle",
        "potted_meat_can",
        "sugar_box",
        "tomato_soup_can",
        "power_drill",
        "cube",
    }
    assert get_object("bleach_cleanser").mass == pytest.approx(1.131)
    with pytest.raises(DyngraspError, match="unknown object 'banana'.*choose one of"):
        get_object("banana")


@pytest.mark.parametrize("name", [n for n, o in OBJECTS.items() if o.ycb])
def test_mesh_is_recentred_upright_and_matches_registry_size(name):
    spec = get_object(name)
    mesh = canonical_mesh(spec)
    com = mesh.center_mass if mesh.is_watertight else mesh.convex_hull.center_mass
    np.testing.assert_allclose(com, 0.0, atol=1e-6)
    np.testing.assert_allclose(mesh.extents, spec.extents, atol=0.005)
    model = object_model(name, "mesh")
    assert model.urdf_path.exists()
    assert model.bottom_z < 0
    np.testing.assert_allclose(model.extents, spec.extents, atol=0.005)


@pytest.mark.parametrize("name", list(OBJECTS))
def test_primitive_stand_in_has_the_registry_size(name):
    model = object_model(name, "primitive")
    np.testing.assert_allclose(model.extents, get_object(name).extents, atol=1e-9)


def test_power_drill_stands_on_its_battery():
    mesh = canonical_mesh(get_object("power_drill"))
    v = mesh.vertices
    low = v[v[:, 2] < v[:, 2].min() + 0.02]
    high = v[v[:, 2] > v[:, 2].max() - 0.02]
    # the battery foot is compact, the barrel on top is long
    assert np.ptp(low[:, 0]) < 0.13 < np.ptp(high[:, 0])


def test_objects_cli_json(capsys):
    assert main(["objects", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["name"] for r in rows} == set(OBJECTS)
