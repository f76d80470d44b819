"""The objects of COERSU's table-top scenario in the simulator (seed 002, Sec. 3.2), their
scenes, their colour views and the ground-truth edge images of the tuner (Sec. 3.1).

The seed's ten prototypes — banana, cucumber, kiwi, eggplant, capsicum, mug, plate,
spoon, fork, knife — and the egg and the lemon of its figures, as compound PyBullet
bodies of primitives and generated ellipsoid meshes, each one rigid body (egg and kiwi
carry a ``soft`` flag: the grasp must not squeeze them). Sizes (metres; x along the
object's long axis at yaw 0, y across, z up) and colours:

=========  ====================================================  ===========  =====
name       shape                                                 x, y, z      mass
=========  ====================================================  ===========  =====
banana     6 capsules (r 0.017) on an arc of radius 0.12 m       0.19, 0.06,  0.15
                                                                 0.034
cucumber   capsule lying, r 0.022                                0.20, 0.044  0.25
kiwi       ellipsoid 0.035 x 0.028 x 0.025 (semi-axes)           0.07, 0.056  0.08
eggplant   ellipsoid 0.08 x 0.035 x 0.032, green stem capsule    0.20, 0.07   0.30
capsicum   ellipsoid 0.045 x 0.042 x 0.038, green stem           0.09, 0.084  0.16
mug        cylinder r 0.04 h 0.095, box handle                   0.105, 0.08  0.30
plate      disc mesh r 0.10 h 0.012 (flat-shaded top)              0.20, 0.20   0.40
spoon      handle box 0.12 x 0.012 x 0.004, bowl ellipsoid       0.17, 0.036  0.04
fork       handle box 0.11 x 0.012, neck, 4 tines 0.035 x 0.004  0.17, 0.026  0.04
knife      handle box 0.09 x 0.018 x 0.012, blade 0.11 x 0.02    0.20, 0.02   0.06
egg        ellipsoid 0.029 x 0.022 x 0.022, lying                0.058, 0.044 0.06
lemon      ellipsoid 0.038 x 0.028 x 0.027                       0.076, 0.056 0.12
=========  ====================================================  ===========  =====

The scene format of :mod:`camproj.sim.scene` holds single primitives and URDFs; these
compound bodies are spawned into a :class:`~camproj.sim.world.SimWorld` built with an
empty scene (:func:`make_coersu_world`), their uids appended to ``object_uids`` so that
the world's settling waits for them. Ground truth (poses, masks, edge images) is for
evaluators and the off-line tuner's labelling step only (a person draws those by hand
in the seed, Fig. 5); the COERSU domain code never reads it.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb

from camproj import _core
from camproj.frames import quat_from_R, rot_z
from camproj.rig.protocols import Intrinsics
from camproj.sim._quiet import quiet_fds
from camproj.sim.render import TINY_PIXEL_OFFSET, _gl, projection_matrix, view_matrix
from camproj.sim.rig_config import RigConfig, ViewConfig
from camproj.sim.scene import Scene
from camproj.sim.world import ARM_JOINTS, FINGER_MAX_M, REST_Q, SimWorld

COERSU_PROTOTYPES = (
    "banana", "cucumber", "kiwi", "eggplant", "capsicum",
    "mug", "plate", "spoon", "fork", "knife",
)  # fmt: skip
COERSU_OBJECTS = COERSU_PROTOTYPES + ("egg", "lemon")

_STEEL = (0.70, 0.72, 0.76, 1.0)
_STEM = (0.25, 0.45, 0.12, 1.0)


@dataclass(frozen=True)
class Part:
    """One primitive of a compound object, in the object's frame (z up, origin on the
    table below the object's centre)."""

    kind: str  # "box", "capsule", "cylinder", "ellipsoid", "disc"
    size: tuple  # box: half extents; capsule/cylinder: (radius, length); ellipsoid: semi-axes;
    # disc: (radius, radius, half height)
    pos: tuple
    rgba: tuple
    yaw_deg: float = 0.0
    axis: str = "z"  # capsule/cylinder axis: "x" lies along the object, "z" upright


@dataclass(frozen=True)
class CoersuObject:
    name: str
    parts: tuple
    mass_kg: float
    size_m: tuple  # bounding box x, y, z
    soft: bool = False

    @property
    def height_m(self) -> float:
        return self.size_m[2]

    @property
    def radius_m(self) -> float:
        """Radius of the object's bounding circle on the table (for placement)."""
        return 0.5 * math.hypot(self.size_m[0], self.size_m[1])


def _banana() -> tuple:
    parts = []
    R, r, n = 0.12, 0.017, 6
    span = 0.19 / R  # arc angle covered by the centres
    yellow = (0.93, 0.80, 0.18, 1.0)
    for i in range(n):
        a = -span / 2 + span * (i + 0.5) / n
        x, y = R * math.sin(a), R * (1 - math.cos(a)) - 0.5 * R * (1 - math.cos(span / 2))
        seg = 2 * R * math.sin(span / (2 * n))
        rr = r * (0.75 if i in (0, n - 1) else 1.0)
        parts.append(Part("capsule", (rr, seg), (x, y, r), yellow, math.degrees(a), "x"))
    return tuple(parts)


def _fork() -> tuple:
    parts = [
        Part("box", (0.055, 0.006, 0.002), (-0.03, 0, 0.002), _STEEL),
        Part("box", (0.012, 0.012, 0.002), (0.037, 0, 0.002), _STEEL),
    ]
    for k in range(4):
        parts.append(
            Part("box", (0.0175, 0.002, 0.002), (0.066, -0.009 + 0.006 * k, 0.002), _STEEL)
        )
    return tuple(parts)


OBJECTS: dict[str, CoersuObject] = {
    "banana": CoersuObject("banana", _banana(), 0.15, (0.19, 0.06, 0.034)),
    "cucumber": CoersuObject(
        "cucumber",
        (Part("capsule", (0.022, 0.156), (0, 0, 0.022), (0.16, 0.42, 0.12, 1.0), 0, "x"),),
        0.25,
        (0.20, 0.044, 0.044),
    ),
    "kiwi": CoersuObject(
        "kiwi",
        (Part("ellipsoid", (0.035, 0.028, 0.025), (0, 0, 0.025), (0.45, 0.32, 0.17, 1.0)),),
        0.08,
        (0.07, 0.056, 0.05),
        soft=True,
    ),
    "eggplant": CoersuObject(
        "eggplant",
        (
            Part("ellipsoid", (0.08, 0.035, 0.032), (0, 0, 0.032), (0.27, 0.08, 0.32, 1.0)),
            Part("capsule", (0.009, 0.02), (0.085, 0, 0.032), _STEM, 0, "x"),
        ),
        0.30,
        (0.20, 0.07, 0.064),
    ),
    "capsicum": CoersuObject(
        "capsicum",
        (
            Part("ellipsoid", (0.045, 0.042, 0.038), (0, 0, 0.038), (0.82, 0.10, 0.07, 1.0)),
            Part("capsule", (0.006, 0.012), (0, 0, 0.078), _STEM, 0, "z"),
        ),
        0.16,
        (0.09, 0.084, 0.09),
    ),
    "mug": CoersuObject(
        "mug",
        (
            Part("cylinder", (0.04, 0.095), (0, 0, 0.0475), (0.20, 0.36, 0.78, 1.0)),
            Part("box", (0.0125, 0.006, 0.03), (0.052, 0, 0.05), (0.20, 0.36, 0.78, 1.0)),
        ),
        0.30,
        (0.105, 0.08, 0.095),
    ),
    "plate": CoersuObject(
        "plate",
        (Part("disc", (0.10, 0.10, 0.006), (0, 0, 0.006), (0.94, 0.94, 0.92, 1.0)),),
        0.40,
        (0.20, 0.20, 0.012),
    ),
    "spoon": CoersuObject(
        "spoon",
        (
            Part("box", (0.06, 0.006, 0.002), (-0.025, 0, 0.002), _STEEL),
            Part("ellipsoid", (0.026, 0.018, 0.006), (0.058, 0, 0.006), _STEEL),
        ),
        0.04,
        (0.17, 0.036, 0.012),
    ),
    "fork": CoersuObject("fork", _fork(), 0.04, (0.17, 0.026, 0.004)),
    "knife": CoersuObject(
        "knife",
        (
            Part("box", (0.045, 0.009, 0.006), (-0.055, 0, 0.006), (0.16, 0.11, 0.08, 1.0)),
            Part("box", (0.055, 0.01, 0.001), (0.045, 0, 0.001), _STEEL),
        ),
        0.06,
        (0.20, 0.02, 0.012),
    ),
    "egg": CoersuObject(
        "egg",
        (Part("ellipsoid", (0.029, 0.022, 0.022), (0, 0, 0.022), (0.95, 0.89, 0.76, 1.0)),),
        0.06,
        (0.058, 0.044, 0.044),
        soft=True,
    ),
    "lemon": CoersuObject(
        "lemon",
        (Part("ellipsoid", (0.038, 0.028, 0.027), (0, 0, 0.027), (0.98, 0.86, 0.12, 1.0)),),
        0.12,
        (0.076, 0.056, 0.054),
    ),
}


def _ellipsoid_obj(n_lat: int = 16, n_lon: int = 32) -> str:
    """Path of a unit-sphere OBJ mesh (scaled per part into an ellipsoid)."""
    path = Path(tempfile.gettempdir()) / "camproj-assets" / f"unit-sphere-{n_lat}x{n_lon}.obj"
    if not path.exists():
        lines = []
        for i in range(n_lat + 1):
            th = math.pi * i / n_lat
            for j in range(n_lon):
                ph = 2 * math.pi * j / n_lon
                x, y, z = math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)
                lines.append(f"v {x:.6f} {y:.6f} {z:.6f}")
                lines.append(f"vn {x:.6f} {y:.6f} {z:.6f}")
        for i in range(n_lat):
            for j in range(n_lon):
                a = i * n_lon + j + 1
                b = i * n_lon + (j + 1) % n_lon + 1
                c, d = a + n_lon, b + n_lon
                lines += [f"f {a}//{a} {c}//{c} {d}//{d}", f"f {a}//{a} {d}//{d} {b}//{b}"]
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text("\n".join(lines) + "\n")
        os.replace(tmp, path)
    return str(path)


def _disc_obj(n_seg: int = 48) -> str:
    """Path of a unit disc OBJ mesh (radius 1, z from -1 to 1; scaled per part): flat
    top and bottom faces with their own vertical normals, and a side with radial ones.
    PyBullet's cylinder primitive shares vertex normals between its top and its side,
    so its top renders with a shading seam across it (a white plate came out as two
    halves of different grey, one of which the segmentation took for the table)."""
    path = Path(tempfile.gettempdir()) / "camproj-assets" / f"unit-disc-{n_seg}.obj"
    if not path.exists():
        v, vn, f = [], [], []
        ring = [(math.cos(2 * math.pi * j / n_seg), math.sin(2 * math.pi * j / n_seg))
                for j in range(n_seg)]  # fmt: skip
        for z in (1.0, -1.0):  # the caps: a centre and a ring, normal +-z
            c = len(v) + 1
            v.append((0.0, 0.0, z))
            v += [(x, y, z) for x, y in ring]
            vn.append((0.0, 0.0, z))
            n = len(vn)
            for j in range(n_seg):
                a, b = c + 1 + j, c + 1 + (j + 1) % n_seg
                f.append((c, a, b) if z > 0 else (c, b, a))
                f[-1] = tuple((i, n) for i in f[-1])
        top = len(v) + 1
        v += [(x, y, 1.0) for x, y in ring] + [(x, y, -1.0) for x, y in ring]
        n0 = len(vn) + 1
        vn += [(x, y, 0.0) for x, y in ring]
        for j in range(n_seg):
            k = (j + 1) % n_seg
            a, b, c2, d = top + j, top + k, top + n_seg + j, top + n_seg + k
            f.append(((a, n0 + j), (c2, n0 + j), (d, n0 + k)))
            f.append(((a, n0 + j), (d, n0 + k), (b, n0 + k)))
        lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
        lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vn]
        lines += ["f " + " ".join(f"{i}//{n}" for i, n in face) for face in f]
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text("\n".join(lines) + "\n")
        os.replace(tmp, path)
    return str(path)


def _shape_args(parts: tuple) -> dict:
    types, radii, lengths, halves, files, scales, pos, orn, rgba = ([] for _ in range(9))
    for p in parts:
        R = rot_z(math.radians(p.yaw_deg))
        if p.kind in ("capsule", "cylinder") and p.axis == "x":
            R = R @ np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], float)  # local z -> x
        types.append(
            {"box": pb.GEOM_BOX, "capsule": pb.GEOM_CAPSULE, "cylinder": pb.GEOM_CYLINDER,
             "ellipsoid": pb.GEOM_MESH, "disc": pb.GEOM_MESH}[p.kind]
        )  # fmt: skip
        radii.append(p.size[0] if p.kind in ("capsule", "cylinder") else 0.0)
        lengths.append(p.size[1] if p.kind in ("capsule", "cylinder") else 0.0)
        halves.append(list(p.size) if p.kind == "box" else [0.0, 0.0, 0.0])
        files.append({"ellipsoid": _ellipsoid_obj, "disc": _disc_obj}.get(p.kind, str)())
        scales.append(list(p.size) if p.kind in ("ellipsoid", "disc") else [1.0, 1.0, 1.0])
        pos.append(list(p.pos))
        orn.append(list(quat_from_R(R)))
        rgba.append(list(p.rgba))
    return dict(
        shapeTypes=types, radii=radii, lengths=lengths, halfExtents=halves, fileNames=files,
        meshScales=scales, rgba=rgba, pos=pos, orn=orn,
    )  # fmt: skip


def spawn_object(world: SimWorld, name: str, xy: tuple, yaw_deg: float) -> int:
    """Add the COERSU object ``name`` to ``world`` at ``xy`` (table frame, metres) turned
    by ``yaw_deg``; returns its uid (appended to ``world.object_uids``)."""
    if name not in OBJECTS:
        raise ValueError(f"name: unknown COERSU object {name!r} (known: {', '.join(OBJECTS)})")
    obj = OBJECTS[name]
    a = _shape_args(obj.parts)
    c = world.client
    common = dict(
        shapeTypes=a["shapeTypes"], radii=a["radii"], lengths=a["lengths"],
        halfExtents=a["halfExtents"], fileNames=a["fileNames"], meshScales=a["meshScales"],
    )  # fmt: skip
    col = pb.createCollisionShapeArray(
        **common, collisionFramePositions=a["pos"], collisionFrameOrientations=a["orn"],
        physicsClientId=c,
    )  # fmt: skip
    vis = pb.createVisualShapeArray(
        **common, rgbaColors=a["rgba"], visualFramePositions=a["pos"],
        visualFrameOrientations=a["orn"], physicsClientId=c,
    )  # fmt: skip
    quat = quat_from_R(rot_z(math.radians(yaw_deg)))
    uid = pb.createMultiBody(
        obj.mass_kg, col, vis, basePosition=[xy[0], xy[1], 0.002], baseOrientation=quat,
        physicsClientId=c,
    )  # fmt: skip
    pb.changeDynamics(
        uid, -1, lateralFriction=0.8, rollingFriction=0.01, spinningFriction=0.01,
        physicsClientId=c,
    )  # fmt: skip
    world.object_uids.append(uid)
    world.spawn_poses.append(world.link_pose(uid, -1))
    world.scene_version += 1
    return uid


def remove_objects(world: SimWorld) -> None:
    """Remove every object of the world (a study reuses one world across its views)."""
    for uid in world.object_uids:
        pb.removeBody(uid, physicsClientId=world.client)
    world.object_uids.clear()
    world.spawn_poses.clear()
    world.scene_version += 1
    world.version += 1


def random_placements(
    names: list,
    seed: int,
    x_m: tuple = (-0.4, 0.4),
    y_m: tuple = (-0.3, 0.25),
    gap_m: float = 0.0,
) -> list:
    """Seeded non-overlapping (name, (x, y), yaw_deg) placements on the table: each
    object's bounding circle (plus ``gap_m``) apart from the others'."""
    rng = np.random.default_rng(seed)
    out: list = []
    for name in names:
        r = OBJECTS[name].radius_m
        for _ in range(500):
            xy = (float(rng.uniform(*x_m)), float(rng.uniform(*y_m)))
            ok = all(math.dist(xy, q) > r + OBJECTS[m].radius_m + gap_m for m, q, _ in out)
            if ok:
                break
        else:
            raise ValueError(f"names: no room for {name!r} on the table")
        out.append((name, xy, float(rng.uniform(-180.0, 180.0))))
    return out


def coersu_rig() -> RigConfig:
    """The COERSU rig: a dining table of 1.8 x 1.3 m, the arm's base at its far side
    (0, 0.62, 0), and the colour camera (the Kinect's colour stream, 640 x 480, 62 deg)
    at (0, -0.55, 0.80) m looking at (0, -0.12, 0): the table fills its whole view, as
    the seed's head camera sees it (Fig. 1)."""
    return RigConfig(
        table_size_m=(1.8, 1.3),
        workspace_x_m=(-0.4, 0.4),
        workspace_y_m=(-0.3, 0.25),
        arm_base_table=(0.0, 0.62, 0.0),
        kinect=ViewConfig((0.0, -0.55, 0.80), (0.0, -0.12, 0.0), 640, 480, 62.0),
    )


def park_arm(world: SimWorld) -> None:
    """Turn the arm's base joint half a turn from its rest pose: the folded arm leans
    away from the table, out of the camera's view (the seed recognises the scene before
    the arm moves, Sec. 3.2)."""
    q = list(REST_Q)
    q[0] += math.pi
    for j, v in zip(ARM_JOINTS, q):
        pb.resetJointState(world.arm_uid, j, v, physicsClientId=world.client)
    world.hold_arm(world.arm_uid, q, FINGER_MAX_M)
    world.version += 1


def make_coersu_world(
    placements: list, seed: int = 0, renderer: str | None = None, rig: RigConfig | None = None
) -> SimWorld:
    """A :class:`SimWorld` (:func:`coersu_rig` by default, empty scene, the arm parked)
    with the COERSU objects of ``placements`` ((name, (x, y), yaw_deg) each) spawned and
    settled."""
    world = SimWorld(Scene(name="coersu", seed=seed), rig=rig or coersu_rig(), renderer=renderer)
    try:
        park_arm(world)
        for name, xy, yaw in placements:
            spawn_object(world, name, xy, yaw)
        world.settle()
    except Exception:
        world.close()
        raise
    return world


# --------------------------------------------------------------------------------------
# views


@dataclass(frozen=True)
class Lighting:
    """A room lighting draw: light direction, ambient and diffuse coefficients, a colour
    cast (per-channel gains) and the sensor's noise (grey levels)."""

    direction: tuple
    ambient: float
    diffuse: float
    gains: tuple
    noise_std: float
    seed: int


def lighting(seed: int) -> Lighting:
    """A seeded lighting: direction within 35 degrees of the renderer's default, ambient
    0.55-0.75, diffuse 0.25-0.45, gains 0.92-1.08 per channel, noise 1.5 grey levels."""
    rng = np.random.default_rng([seed, 7])
    base = np.array([0.3, -0.4, 1.0]) / np.linalg.norm([0.3, -0.4, 1.0])
    tilt = np.radians(rng.uniform(0, 35))
    az = rng.uniform(0, 2 * np.pi)
    perp = np.cross(base, [1.0, 0, 0])
    perp /= np.linalg.norm(perp)
    perp2 = np.cross(base, perp)
    d = np.cos(tilt) * base + np.sin(tilt) * (np.cos(az) * perp + np.sin(az) * perp2)
    return Lighting(
        tuple(float(v) for v in d), float(rng.uniform(0.55, 0.75)), float(rng.uniform(0.25, 0.45)),
        tuple(float(v) for v in rng.uniform(0.92, 1.08, 3)), 1.5, int(seed),
    )  # fmt: skip


def render_colour(
    world: SimWorld, T_table_cam: np.ndarray, intr: Intrinsics, light: Lighting
) -> tuple[np.ndarray, np.ndarray]:
    """(rgb (H, W, 3) uint8 under ``light`` with sensor noise, segmentation (H, W) int32)
    of a pinhole view of the world (projector dark)."""
    egl = world.renderer.name == "egl"
    offset = (0.0, 0.0) if egl else TINY_PIXEL_OFFSET
    with quiet_fds():  # the EGL plugin reports its GL vendor on some calls
        _, _, rgba, _, seg = pb.getCameraImage(
            intr.width, intr.height,
            viewMatrix=_gl(view_matrix(T_table_cam)),
            projectionMatrix=_gl(projection_matrix(intr, pixel_offset=offset)),
            renderer=pb.ER_BULLET_HARDWARE_OPENGL if egl else pb.ER_TINY_RENDERER,
            shadow=0, lightDirection=list(light.direction), lightAmbientCoeff=light.ambient,
            lightDiffuseCoeff=light.diffuse, lightSpecularCoeff=0.02,
            flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX, physicsClientId=world.client,
        )  # fmt: skip
    H, W = intr.height, intr.width
    rgb = np.reshape(np.asarray(rgba, np.uint8), (H, W, 4))[:, :, :3].astype(np.float64)
    rng = np.random.default_rng([light.seed, 11])
    rgb = rgb * np.asarray(light.gains)[None, None, :] + rng.normal(0, light.noise_std, rgb.shape)
    rgb = np.clip(np.round(rgb), 0, 255).astype(np.uint8)
    seg = np.reshape(np.asarray(seg, np.int64), (H, W)).astype(np.int32)
    return np.ascontiguousarray(rgb), seg


def object_label_image(segmentation: np.ndarray, object_uids: list) -> np.ndarray:
    """(H, W) int32: 1 + the index in ``object_uids`` of the object each pixel shows, 0
    for the table, the floor, the wall, the arm and nothing (truth)."""
    uid_img = np.where(segmentation >= 0, segmentation & 0xFFFFFF, -1)
    out = np.zeros(segmentation.shape, np.int32)
    for i, uid in enumerate(object_uids):
        out[uid_img == uid] = i + 1
    return out


def truth_edge_image(segmentation: np.ndarray, object_uids: list) -> np.ndarray:
    """Ground-truth edge image (H, W) uint8 of a rendered view (the seed's hand-labelled
    Fig. 5): the boundaries between the objects and everything else, both sides, by the
    segmentation kernel's own rule (``_core.coersu_label_edges``). Truth: for the
    off-line tuner's labelling step only."""
    return _core.coersu_label_edges(object_label_image(segmentation, object_uids))


def object_truth(world: SimWorld) -> list:
    """Per COERSU object of the world (those spawned by :func:`spawn_object`): uid,
    settled position (table frame, metres) and yaw of its long (x) axis, degrees."""
    out = []
    for uid in world.object_uids:
        T = world.link_pose(uid, -1)
        x = T[:3, 0]
        out.append(
            {
                "uid": uid,
                "position_table": T[:3, 3].tolist(),
                "yaw_deg": float(np.degrees(np.arctan2(x[1], x[0]))),
            }
        )
    return out
