"""Scene files, their validation, the object library and the scene generator."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pybullet
import pytest

from camproj.errors import SceneError
from camproj.geometry import convex_polygons_distance, convex_polygons_overlap
from camproj.sim.generator import generate_scene, single_object_scene
from camproj.sim.library import LIBRARY, library_names, library_object
from camproj.sim.rig_config import RigConfig
from camproj.sim.scene import (
    ObjectSpec,
    Scene,
    load_scene,
    parse_object,
    parse_scene,
    save_scene,
    scene_to_dict,
)
from camproj.sim.shapes import (
    box_table,
    footprint_table,
    object_height_m,
    resolve_urdf,
    resting_height_m,
    spawn_orientation_quat,
    spawn_rotation,
    urdf_aabb,
)

SCENES = Path(__file__).resolve().parents[1] / "examples" / "scenes"
CFG = RigConfig()

BASE = {
    "name": "t",
    "seed": 1,
    "objects": [
        {"shape": "box", "size": [0.1, 0.05, 0.04], "xy": [0.0, 0.0]},
        {"shape": "sphere", "radius": 0.03, "xy": [0.2, 0.0]},
    ],
}


def _with(**changes: object) -> dict:
    """BASE with top-level keys replaced (None removes) or objects patched."""
    d = copy.deepcopy(BASE)
    for k, v in changes.items():
        if k.startswith("o0_") or k.startswith("o1_"):
            i, key = int(k[1]), k[3:]
            if v is None:
                d["objects"][i].pop(key, None)
            else:
                d["objects"][i][key] = v
        elif v is None:
            d.pop(k, None)
        else:
            d[k] = v
    return d


# --- round trips -----------------------------------------------------------------------


def test_two_things_example_parses_and_round_trips(tmp_path):
    s = load_scene(SCENES / "two-things.json")
    assert s.name == "two-things" and s.seed == 3 and len(s.objects) == 4
    shapes = [o.shape for o in s.objects]
    assert shapes == ["box", "cylinder", "sphere", "urdf"]
    assert s.objects[1].lying and s.objects[3].urdf == "duck_vhacd.urdf"
    assert s.objects[3].rgba is None  # the URDF keeps its colours
    assert parse_scene(scene_to_dict(s)) == s
    save_scene(s, tmp_path / "s.json")
    assert load_scene(tmp_path / "s.json") == s


def test_default_scene():
    s = load_scene(SCENES / "default.json")
    assert len(s.objects) == 4
    assert len({o.shape for o in s.objects}) == 4
    assert all(o.name in LIBRARY for o in s.objects)
    feet = [footprint_table(o) for o in s.objects]
    for i, o in enumerate(s.objects):
        assert _in_workspace(o.xy)
        for j in range(i + 1, len(feet)):
            assert convex_polygons_distance(feet[i], feet[j]) > 0.03


def test_defaults_and_overrides_round_trip():
    d = {
        "name": "over",
        "objects": [{"shape": "capsule", "radius": 0.02, "height": 0.05, "xy": [0, 0]}],
        "camera": {"hfov_deg": 58.0},
        "lighting": {"room_gain": 0.8},
    }
    s = parse_scene(d)
    assert s.seed == 0
    assert s.objects[0].rgba == (0.5, 0.5, 0.5, 1.0) and s.objects[0].yaw_deg == 0.0
    assert s.rig_config().kinect.hfov_deg == 58.0
    assert s.rig_config().lighting.room_gain == 0.8
    out = scene_to_dict(s)
    assert out["camera"] == {"hfov_deg": 58.0}
    assert parse_scene(out) == s
    assert parse_scene({"name": "empty", "objects": []}).objects == ()


@pytest.mark.parametrize(
    "args",
    [
        (0, "single", None),
        (5, "single", None),
        (1, "multi", None),
        (2, "multi", False),
        (3, "multi", True),
    ],
)
def test_generated_scenes_round_trip(args, tmp_path):
    s = generate_scene(*args)
    assert parse_scene(scene_to_dict(s)) == s
    save_scene(s, tmp_path / "g.json")
    assert load_scene(tmp_path / "g.json") == s
    json.dumps(scene_to_dict(s))  # plain JSON types only


def test_roll_round_trips(tmp_path):
    d = {
        "name": "rolled",
        "objects": [
            {"urdf": "duck_vhacd.urdf", "xy": [0.0, 0.0], "yaw_deg": 30, "roll_deg": 90},
            {"urdf": "duck_vhacd.urdf", "xy": [0.2, 0.0], "roll_deg": -12.5},
            {"urdf": "duck_vhacd.urdf", "xy": [-0.2, 0.0], "roll_deg": 0},
        ],
    }
    s = parse_scene(d)
    assert [o.roll_deg for o in s.objects] == [90.0, -12.5, 0.0]
    out = scene_to_dict(s)
    assert out["objects"][0]["roll_deg"] == 90.0 and out["objects"][1]["roll_deg"] == -12.5
    assert "roll_deg" not in out["objects"][2]  # the default is left out
    assert parse_scene(out) == s
    save_scene(s, tmp_path / "r.json")
    assert load_scene(tmp_path / "r.json") == s
    assert ObjectSpec("box", (0, 0), size=(0.1, 0.1, 0.1)).roll_deg == 0.0


# --- errors ----------------------------------------------------------------------------

ERROR_CASES = {
    "unknown top-level key": (_with(objets=[]), "objets"),
    "missing name": (_with(name=None), "name"),
    "wrong type seed": (_with(seed="3"), "seed"),
    "objects not a list": (_with(objects={"a": 1}), "objects"),
    "unknown object key": (_with(o0_colour=[1, 0, 0, 1]), "objects[0].colour"),
    "box without size": (_with(o0_size=None), "objects[0].size"),
    "zero box size": (_with(o0_size=[0.1, 0.0, 0.04]), "objects[0].size"),
    "box size wrong length": (_with(o0_size=[0.1, 0.05]), "objects[0].size"),
    "radius on a box": (_with(o0_radius=0.02), "objects[0].radius"),
    "negative radius": (_with(o1_radius=-0.03), "objects[1].radius"),
    "sphere without radius": (_with(o1_radius=None), "objects[1].radius"),
    "radius wrong type": (_with(o1_radius="big"), "objects[1].radius"),
    "unknown shape": (_with(o0_shape="cone"), "objects[0].shape"),
    "no shape nor urdf": (_with(o0_shape=None), "objects[0]"),
    "shape and urdf": (_with(o0_urdf="duck_vhacd.urdf"), "objects[0]"),
    "lying sphere": (_with(o1_lying=True), "objects[1].lying"),
    "lying box": (_with(o0_lying=True), "objects[0].lying"),
    "missing xy": (_with(o0_xy=None), "objects[0].xy"),
    "xy wrong type": (_with(o0_xy="middle"), "objects[0].xy"),
    "yaw wrong type": (_with(o0_yaw_deg=[30]), "objects[0].yaw_deg"),
    "roll on a box": (_with(o0_roll_deg=90), "objects[0].roll_deg"),
    "roll on a sphere": (_with(o1_roll_deg=0), "objects[1].roll_deg"),
    "rgba out of range": (_with(o0_rgba=[1.2, 0.1, 0.1, 1.0]), "objects[0].rgba"),
    "rgba three numbers": (_with(o0_rgba=[0.2, 0.1, 0.1]), "objects[0].rgba"),
    "off table": (_with(o1_xy=[0.49, 0.0]), "objects[1]"),
    "off table far": (_with(o1_xy=[0.0, -3.0]), "objects[1]"),
    "interpenetrating": (_with(o1_xy=[0.07, 0.0]), "objects[0]/objects[1]"),
    "bad camera override": (_with(camera={"hfov_deg": -5}), "camera.hfov_deg"),
    "unknown camera key": (_with(camera={"fov": 50}), "camera.fov"),
    "bad lighting": (_with(lighting={"room_gain": 0}), "lighting.room_gain"),
}


@pytest.mark.parametrize("case", sorted(ERROR_CASES))
def test_documented_errors(case):
    data, field = ERROR_CASES[case]
    with pytest.raises(SceneError) as err:
        parse_scene(data, "bad.json")
    assert err.value.field == field
    text = str(err.value)
    assert field in text and "bad.json" in text
    assert "\n" not in text and len(err.value.message) > 10


URDF_CASES = {
    "missing urdf file": ({"urdf": "no/such.urdf", "xy": [0, 0]}, "objects[0].urdf"),
    "absolute urdf": ({"urdf": "/etc/passwd", "xy": [0, 0]}, "objects[0].urdf"),
    "size on a urdf": (
        {"urdf": "duck_vhacd.urdf", "size": [1, 1, 1], "xy": [0, 0]},
        "objects[0].size",
    ),
    "zero scale": ({"urdf": "duck_vhacd.urdf", "scale": 0, "xy": [0, 0]}, "objects[0].scale"),
    "roll a string": (
        {"urdf": "duck_vhacd.urdf", "roll_deg": "90", "xy": [0, 0]},
        "objects[0].roll_deg",
    ),
    "roll a bool": (
        {"urdf": "duck_vhacd.urdf", "roll_deg": True, "xy": [0, 0]},
        "objects[0].roll_deg",
    ),
    "roll a list": (
        {"urdf": "duck_vhacd.urdf", "roll_deg": [90], "xy": [0, 0]},
        "objects[0].roll_deg",
    ),
}


@pytest.mark.parametrize("case", sorted(URDF_CASES))
def test_urdf_errors(case):
    obj, field = URDF_CASES[case]
    with pytest.raises(SceneError) as err:
        parse_scene({"name": "u", "objects": [obj]})
    assert err.value.field == field


def test_bad_json_names_line_and_column(tmp_path):
    p = tmp_path / "broken.json"
    p.write_text('{"name": "x",\n  "objects": [\n    {"shape": "box",,}\n  ]}\n')
    with pytest.raises(SceneError) as err:
        load_scene(p)
    assert err.value.field == "json"
    assert "line 3" in err.value.message and "column" in err.value.message
    assert str(p) in str(err.value)


def test_duplicate_key_and_missing_file(tmp_path):
    p = tmp_path / "dup.json"
    p.write_text('{"name": "x", "name": "y"}')
    with pytest.raises(SceneError, match="twice"):
        load_scene(p)
    with pytest.raises(SceneError, match="cannot read"):
        load_scene(tmp_path / "absent.json")


def test_touching_is_fine_and_small_overlap_tolerated():
    touching = _with(o1_shape="box", o1_radius=None, o1_size=[0.1, 0.05, 0.04], o1_xy=[0.1, 0.0])
    parse_scene(touching)
    tolerated = copy.deepcopy(touching)
    tolerated["objects"][1]["xy"] = [0.0995, 0.0]  # 0.5 mm overlap
    parse_scene(tolerated)
    too_much = copy.deepcopy(touching)
    too_much["objects"][1]["xy"] = [0.098, 0.0]  # 2 mm overlap
    with pytest.raises(SceneError, match="2.0 mm"):
        parse_scene(too_much)


# --- geometry --------------------------------------------------------------------------


def _ccw_convex(poly: np.ndarray) -> bool:
    e = np.roll(poly, -1, axis=0) - poly
    cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    return bool(np.all(cross > -1e-12) and cross.sum() > 0)


def test_footprints():
    box = ObjectSpec("box", (0.1, 0.2), 90.0, size=(0.12, 0.05, 0.04))
    f = footprint_table(box)
    assert f.shape == (4, 2) and _ccw_convex(f)
    np.testing.assert_allclose(f.min(axis=0), [0.075, 0.14], atol=1e-12)
    np.testing.assert_allclose(f.max(axis=0), [0.125, 0.26], atol=1e-12)
    sphere = ObjectSpec("sphere", (0.0, 0.0), radius=0.03)
    assert footprint_table(sphere).shape == (32, 2)
    assert np.allclose(np.linalg.norm(footprint_table(sphere), axis=1), 0.03)
    lying = ObjectSpec("cylinder", (0.0, 0.0), 90.0, radius=0.02, height=0.1, lying=True)
    f = footprint_table(lying)
    np.testing.assert_allclose(f.max(axis=0) - f.min(axis=0), [0.04, 0.1], atol=1e-12)
    capsule = ObjectSpec("capsule", (0.0, 0.0), 0.0, radius=0.02, height=0.1, lying=True)
    f = footprint_table(capsule)
    assert _ccw_convex(f)
    np.testing.assert_allclose(f.max(axis=0) - f.min(axis=0), [0.14, 0.04], atol=1e-12)
    upright = ObjectSpec("capsule", (0.0, 0.0), radius=0.02, height=0.1)
    assert np.allclose(np.linalg.norm(footprint_table(upright), axis=1), 0.02)
    duck = ObjectSpec("urdf", (0.0, 0.0), 30.0, urdf="duck_vhacd.urdf")
    assert footprint_table(duck).shape[0] > 4 and _ccw_convex(footprint_table(duck))
    assert box_table(duck).shape == (4, 2) and _ccw_convex(box_table(duck))
    for name in library_names():
        assert _ccw_convex(footprint_table(library_object(name, (0.0, 0.0), 37.0)))


def test_resting_heights():
    assert resting_height_m(ObjectSpec("box", (0, 0), size=(0.1, 0.1, 0.04))) == 0.02
    assert resting_height_m(ObjectSpec("sphere", (0, 0), radius=0.03)) == 0.03
    cyl = ObjectSpec("cylinder", (0, 0), radius=0.03, height=0.1)
    assert resting_height_m(cyl) == pytest.approx(0.05)
    cap = ObjectSpec("capsule", (0, 0), radius=0.02, height=0.1)
    assert resting_height_m(cap) == pytest.approx(0.07)
    lying = ObjectSpec("capsule", (0, 0), radius=0.02, height=0.1, lying=True)
    assert resting_height_m(lying) == pytest.approx(0.02)
    lego = ObjectSpec("urdf", (0, 0), urdf="lego/lego.urdf", scale=2.0)
    assert 0.02 < resting_height_m(lego) < 0.03


def test_spawn_orientation_matches_pybullet():
    for lying in (False, True):
        for yaw in (-180.0, -95.0, 0.0, 30.0, 90.0, 180.0):
            o = ObjectSpec("cylinder", (0, 0), yaw, radius=0.01, height=0.05, lying=lying)
            q = spawn_orientation_quat(o)
            R = np.array(pybullet.getMatrixFromQuaternion(q)).reshape(3, 3)
            np.testing.assert_allclose(R, spawn_rotation(o), atol=1e-9)
            axis = R @ [0.0, 0.0, 1.0]
            want = (
                [math.cos(math.radians(yaw)), math.sin(math.radians(yaw)), 0]
                if lying
                else [0, 0, 1]
            )
            np.testing.assert_allclose(axis, want, atol=1e-9)


def test_rolled_spawn_orientation_matches_pybullet():
    for roll in (-90.0, 37.0, 90.0, 110.0):
        for yaw in (-150.0, 0.0, 30.0, 90.0):
            o = ObjectSpec("urdf", (0, 0), yaw, urdf="duck_vhacd.urdf", roll_deg=roll)
            R = np.array(pybullet.getMatrixFromQuaternion(spawn_orientation_quat(o))).reshape(3, 3)
            np.testing.assert_allclose(R, spawn_rotation(o), atol=1e-9)
            # roll about the table's x axis first, then the yaw: R = Rz(yaw) Rx(roll)
            want = pybullet.getMatrixFromQuaternion(
                pybullet.getQuaternionFromEuler([math.radians(roll), 0.0, math.radians(yaw)])
            )
            np.testing.assert_allclose(R, np.reshape(want, (3, 3)), atol=1e-9)
            # the base x axis stays level, so the yaw read off the pose is the yaw
            assert math.degrees(math.atan2(R[1, 0], R[0, 0])) == pytest.approx(yaw)
    duck = ObjectSpec("urdf", (0, 0), 0.0, urdf="duck_vhacd.urdf", roll_deg=90.0)
    np.testing.assert_allclose(spawn_rotation(duck) @ [0, 1, 0], [0, 0, 1], atol=1e-12)  # y-up


def _pybullet_aabb(urdf: str, scale: float, roll_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """PyBullet's AABB of a URDF's base at Rx(roll), measured in a client of its own."""
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(
            resolve_urdf(urdf),
            baseOrientation=pybullet.getQuaternionFromEuler([math.radians(roll_deg), 0, 0]),
            useFixedBase=True,
            globalScaling=scale,
            physicsClientId=cid,
        )
        lo, hi = pybullet.getAABB(body, -1, physicsClientId=cid)
    finally:
        pybullet.disconnect(cid)
    return np.array(lo), np.array(hi)


def test_rolled_duck_geometry_matches_pybullet():
    lo, hi = _pybullet_aabb("duck_vhacd.urdf", 0.85, 90.0)
    for yaw in (0.0, 90.0, 30.0):
        duck = parse_object(
            {"urdf": "duck_vhacd.urdf", "scale": 0.85, "roll_deg": 90, "xy": [0.1, -0.05],
             "yaw_deg": yaw}
        )  # fmt: skip
        assert resting_height_m(duck) == pytest.approx(-lo[2], abs=1e-5)
        assert object_height_m(duck) == pytest.approx(hi[2] - lo[2], abs=1e-5)
        c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
        R = np.array([[c, -s], [s, c]])
        corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
        np.testing.assert_allclose(box_table(duck), corners @ R.T + [0.1, -0.05], atol=1e-5)
        # the footprint, the hull of the mesh seen from above, lies inside that box
        local = (footprint_table(duck) - [0.1, -0.05]) @ R
        assert np.all(local >= corners.min(axis=0) - 1e-6)
        assert np.all(local <= corners.max(axis=0) + 1e-6)
    # standing, the duck is taller than lying on its side
    lying = ObjectSpec("urdf", (0, 0), urdf="duck_vhacd.urdf", scale=0.85)
    assert object_height_m(duck) > object_height_m(lying) + 0.01
    assert resting_height_m(duck) == pytest.approx(0.0, abs=1e-3)  # base origin at its bottom


def test_rolled_mesh_box_is_tight():
    """Off a multiple of 90 degrees PyBullet's box of a turned mesh is loose; the scene's
    bounds the collision vertices padded by the margin, within PyBullet's box."""
    loose_lo, loose_hi = _pybullet_aabb("teddy_vhacd.urdf", 1.0, 110.0)
    lo, hi = urdf_aabb("teddy_vhacd.urdf", 1.0, 110.0)
    assert np.all(lo >= loose_lo - 1e-9) and np.all(hi <= loose_hi + 1e-9)
    assert hi[2] - lo[2] < loose_hi[2] - loose_lo[2] - 0.01
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(
            resolve_urdf("teddy_vhacd.urdf"),
            baseOrientation=pybullet.getQuaternionFromEuler([math.radians(110.0), 0, 0]),
            useFixedBase=True,
            physicsClientId=cid,
        )
        n, verts = pybullet.getMeshData(body, -1, physicsClientId=cid)
        pos, orn = pybullet.getBasePositionAndOrientation(body, physicsClientId=cid)
        R = np.array(pybullet.getMatrixFromQuaternion(orn)).reshape(3, 3)
    finally:
        pybullet.disconnect(cid)
    v = np.array(verts) @ R.T + pos
    assert n > 100
    np.testing.assert_allclose(v.min(axis=0) - lo, 0.004, atol=2e-4)  # PyBullet's margin
    np.testing.assert_allclose(hi - v.max(axis=0), 0.004, atol=2e-4)


def test_library_meshes_stand_upright():
    """Dropped on a plane as the world spawns them, the library's meshes stay put."""
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        pybullet.setGravity(0, 0, -9.81, physicsClientId=cid)
        pybullet.loadURDF(resolve_urdf("plane.urdf"), physicsClientId=cid)
        for name in ("duck", "teddy", "mug", "lego_brick"):
            o = library_object(name, (0.0, 0.0), 40.0)
            q0 = spawn_orientation_quat(o)
            body = pybullet.loadURDF(
                resolve_urdf(o.urdf),
                [0.0, 0.0, resting_height_m(o) + 0.002],
                q0,
                globalScaling=o.scale,
                physicsClientId=cid,
            )
            pybullet.changeDynamics(
                body, -1, lateralFriction=0.8, rollingFriction=0.002, spinningFriction=0.002,
                physicsClientId=cid,
            )  # fmt: skip
            for _ in range(480):  # 2 s
                pybullet.stepSimulation(physicsClientId=cid)
            q1 = pybullet.getBasePositionAndOrientation(body, physicsClientId=cid)[1]
            turned = math.degrees(2 * math.acos(min(1.0, abs(float(np.dot(q0, q1))))))
            assert turned < 15.0, (name, turned)
            top = pybullet.getAABB(body, -1, physicsClientId=cid)[1][2]
            shape = pybullet.getCollisionShapeData(body, -1, physicsClientId=cid)[0][2]
            if shape == pybullet.GEOM_MESH:  # PyBullet's box of a turned mesh is loose
                pos, orn = pybullet.getBasePositionAndOrientation(body, physicsClientId=cid)
                R = np.array(pybullet.getMatrixFromQuaternion(orn)).reshape(3, 3)
                verts = np.array(pybullet.getMeshData(body, -1, physicsClientId=cid)[1])
                top = float((verts @ R.T + pos)[:, 2].max())
            # its top where the scene says (which pads by the collision margin)
            assert object_height_m(o) - 0.01 < top < object_height_m(o) + 0.001, name
            pybullet.removeBody(body, physicsClientId=cid)
    finally:
        pybullet.disconnect(cid)


def test_polygon_overlap_and_distance():
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float) * 0.1
    assert not convex_polygons_overlap(sq, sq + [0.1, 0.0])  # touching
    assert not convex_polygons_overlap(sq, sq + [0.0995, 0.0])  # 0.5 mm
    assert convex_polygons_overlap(sq, sq + [0.098, 0.0])  # 2 mm
    assert convex_polygons_overlap(sq, sq + [0.01, 0.01])
    assert convex_polygons_distance(sq, sq + [0.13, 0.0]) == pytest.approx(0.03)
    assert convex_polygons_distance(sq, sq + [0.13, 0.14]) == pytest.approx(0.05)
    assert convex_polygons_distance(sq, sq + [0.098, 0.0]) == pytest.approx(-0.002)


# --- library ---------------------------------------------------------------------------


def test_library():
    names = library_names()
    assert len(names) >= 20 and len(set(names)) == len(names)
    assert names == library_names()  # stable order
    assert {s.get("shape", "urdf") for s in LIBRARY.values()} == {
        "box",
        "cylinder",
        "capsule",
        "sphere",
        "urdf",
    }
    table = np.array(CFG.table_rgba[:3])
    low_contrast = 0
    for name in names:
        o = library_object(name, (0.05, -0.02), 20.0)
        assert o.name == name and o.xy == (0.05, -0.02) and o.yaw_deg == 20.0
        assert "xy" not in LIBRARY[name] and "yaw_deg" not in LIBRARY[name]
        if o.shape == "urdf":
            assert Path(resolve_urdf(o.urdf)).is_file()
        parse_scene(scene_to_dict(Scene("lib", 0, (o,))))
        local = footprint_table(library_object(name, (0.0, 0.0), 0.0))
        extent = local.max(axis=0) - local.min(axis=0)
        assert object_height_m(o) <= 0.15, name
        assert 0.015 <= extent.max() <= 0.17, name
        assert extent.min() <= 0.08, name
        if name in ("duck", "teddy"):  # rolled upright: their standing height
            assert 0.06 <= object_height_m(o) <= 0.12, name
            assert o.roll_deg != 0.0, name
        if o.rgba is not None and np.abs(np.array(o.rgba[:3]) - table).max() < 0.15:
            low_contrast += 1
    assert low_contrast >= 1
    with pytest.raises(SceneError, match="unknown library object"):
        library_object("unicorn", (0, 0), 0)


# --- generator -------------------------------------------------------------------------


def _in_workspace(xy: tuple[float, float]) -> bool:
    return (
        CFG.workspace_x_m[0] <= xy[0] <= CFG.workspace_x_m[1]
        and CFG.workspace_y_m[0] <= xy[1] <= CFG.workspace_y_m[1]
    )


def _segment_hits_polygon(p0: np.ndarray, p1: np.ndarray, poly: np.ndarray) -> bool:
    """Whether segment p0-p1 meets a convex polygon (sampled finely)."""
    t = np.linspace(0.0, 1.0, 4001)[:, None]
    pts = p0 + t * (p1 - p0)
    e = np.roll(poly, -1, axis=0) - poly
    rel = pts[:, None, :] - poly[None]
    cross = e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0]
    return bool(np.any(np.all(cross >= -1e-12, axis=1)))


def _occluding_pairs(scene: Scene) -> list[tuple[int, int]]:
    cam = np.array(CFG.kinect.position_table[:2])
    pairs = []
    for i, near in enumerate(scene.objects):
        for j, far in enumerate(scene.objects):
            if i == j:
                continue
            nxy, fxy = np.array(near.xy), np.array(far.xy)
            if np.linalg.norm(nxy - cam) >= np.linalg.norm(fxy - cam):
                continue  # near must be nearer the camera
            foot = footprint_table(near)
            radius = float(np.linalg.norm(foot - nxy, axis=1).max())
            d = fxy - cam
            t = np.clip((nxy - cam) @ d / (d @ d), 0, 1)
            if _segment_hits_polygon(cam, fxy, foot) or np.linalg.norm(cam + t * d - nxy) <= radius:
                pairs.append((i, j))
    return pairs


def test_generator_is_deterministic():
    for args in [(7, "single"), (7, "multi"), (7, "multi", True), (7, "multi", False)]:
        assert generate_scene(*args) == generate_scene(*args)
    assert generate_scene(1) != generate_scene(2)
    assert generate_scene(1, "multi") != generate_scene(2, "multi")
    assert generate_scene(1, "multi", True) != generate_scene(2, "multi", True)


@pytest.mark.parametrize("seed", range(8))
def test_generated_single_and_multi_valid(seed):
    single = generate_scene(seed)
    assert len(single.objects) == 1 and single.name.startswith(f"single-{seed}-")
    multi = generate_scene(seed, "multi")
    assert 3 <= len(multi.objects) <= 5 and multi.name == f"multi-{seed}"
    sep = generate_scene(seed, "multi", occlusion=False)
    assert sep.name == f"multi-{seed}-sep"
    for s in (single, multi, sep):
        assert parse_scene(scene_to_dict(s)) == s
        assert all(_in_workspace(o.xy) for o in s.objects)
        assert all(o.name in LIBRARY for o in s.objects)
    feet = [footprint_table(o) for o in sep.objects]
    for i in range(len(feet)):
        for j in range(i + 1, len(feet)):
            assert convex_polygons_distance(feet[i], feet[j]) >= 0.03 - 1e-9


@pytest.mark.parametrize("seed", range(10))
def test_occlusion_scenes_have_an_occluding_pair(seed):
    s = generate_scene(seed, "multi", occlusion=True)
    assert s.name == f"multi-{seed}-occ"
    assert all(_in_workspace(o.xy) for o in s.objects)
    pairs = _occluding_pairs(s)
    assert pairs, s
    gaps = [
        convex_polygons_distance(footprint_table(s.objects[i]), footprint_table(s.objects[j]))
        for i, j in pairs
    ]
    assert min(gaps) <= 0.010 + 1e-9 and max(gaps) >= -0.001


def test_generator_options():
    s = generate_scene(4, "multi", n_objects=2, object_names=["mug", "orange"])
    assert sorted(o.name for o in s.objects) == ["mug", "orange"]
    s = generate_scene(4, "multi", occlusion=True, n_objects=2)
    assert len(s.objects) == 2 and _occluding_pairs(s)
    assert len(generate_scene(9, "multi", n_objects=6).objects) == 6
    for bad in (
        {"kind": "crowd"},
        {"object_names": ["unicorn"]},
        {"kind": "single", "occlusion": True},
        {"kind": "multi", "n_objects": 0},
        {"kind": "multi", "occlusion": True, "object_names": ["mug", "duck"]},
    ):
        with pytest.raises(SceneError):
            generate_scene(0, **bad)


def test_single_object_scenes():
    s = single_object_scene("mug", 2)
    assert s.name == "single-mug-p2" and s.objects[0].name == "mug"
    assert single_object_scene("mug", 2) == s
    for name in library_names():
        poses = [single_object_scene(name, k).objects[0] for k in range(5)]
        assert len({o.xy for o in poses}) == 5 and len({o.yaw_deg for o in poses}) == 5
        assert all(_in_workspace(o.xy) for o in poses)
    with pytest.raises(SceneError):
        single_object_scene("mug", 5)
