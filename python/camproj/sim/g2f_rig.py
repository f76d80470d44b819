"""The simulated rig of seed 003 (gross-to-fine stereo servoing; issue #16).

A Panda mounted at a wheelchair's seat height (base 0.50 m above the floor, as a WMRA is
fixed beside the seat; on a lift like the seed's Manus, lowered to 0.25 m for the floor)
beside a high table (top 0.75 m), a low table (0.45 m) and the floor; a narrow-baseline
stereo pair in its hand (two 320 x 240 grey cameras, 6 cm baseline, 60° horizontal field:
"wide angle", seed §IV); boxes whose side faces carry procedural labels
(:func:`camproj.g2f.synthetic.textured_template`, one per face, mapped on an OBJ box
through a texture atlas), standing upright or lying.

World frame (PyBullet's): origin on the floor below the arm's base, z up, x toward the
high table. The arm's reference frame ``a`` (that of ``hand_pose``) is this world frame.

Injected errors (seeded by the scene's ``error_seed``; the system knows only the
nominal values), :class:`Errors`:

* joint offsets: the encoders read ``q_true + offset``, offset ~ N(0, joint_sd_deg);
* hand-eye: the stereo head's true mount is the nominal one times a small pose error
  (translation ~ N(0, handeye_sd_m) per axis, rotation ~ N(0, handeye_sd_deg) per axis);
* stereo extrinsics: the right camera's true pose in the left one likewise
  (stereo_sd_m, stereo_sd_deg).
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
import pybullet as pb
import pybullet_data

from camproj.frames import inv_T, look_at, make_T, quat_from_R
from camproj.rig.protocols import Intrinsics
from camproj.sim.devices import SimArm, SimGripper, SimStereoCamera
from camproj.sim.render import Renderer
from camproj.sim.rig_config import RigConfig
from camproj.sim.world import ARM_JOINTS, FINGER_JOINTS, HAND_LINK, SimWorld

# At seat height, where a WMRA is fixed to the side frame. 0.70 m (the armrest) put the
# floor's template views out of reach and the high table's square-on view at the Panda's
# joint limits (scripts/g2f_reach.py: IK of every template viewpoint, 8 rolls).
BASE_HEIGHT_M = 0.50
# The Manus of seed 003 has a lift (its "+1 (lift)" degree of freedom, §IV); the rig's
# Panda stands on one: a scene's ``base_m`` lowers it (the user lowers the lift for an
# object on the floor, as a Manus user does). At 0.50 m no roll of the square-on view of
# an upright box on the floor is reachable; at 0.25 m all of them are (scripts/g2f_reach.py).
FLOOR_BASE_M = 0.25
SUPPORTS_M = {"high": 0.75, "low": 0.45, "floor": 0.0}
# support centre (x, y) in the world frame and its top's size; the high table 0.60 m ahead
# (at 0.52 m its square-on view needs the hand folded back within 0.25 m of the base)
# (the floor's patch on the arm's -y axis like the low table on +y, so that a box's face
# can face the arm: at (0.20, -0.50) the upright box's face was 30° off the arm's line
# and its view at the voted prototype out of reach; tuning seed 10020)
# (0.65 m out, not 0.50: with the lift lowered, no IK solution of the upright box's
# square-on view at 0.50 m kept every link 5 cm above the floor and the arm on the
# target's side; tuning error seed 10020, docs/parameters.md)
SUPPORT_XY = {"high": (0.60, 0.0), "low": (0.0, 0.55), "floor": (0.0, -0.65)}
SUPPORT_SIZE = (0.5, 0.5)
# the start pose's back-off and height (m) by support: the floor's 0.25 m back (0.34 m at
# the floor patch 0.65 m out had no IK solution; 0.25 m: an arm on the target's side)
START_BACK_UP_M = {"floor": (0.25, 0.22)}
BOX_SIZE_M = (0.06, 0.05, 0.15)  # x (front width), y (depth), z (height) when upright
STEREO_PX = (320, 240)
STEREO_HFOV_DEG = 60.0
BASELINE_M = 0.06
FACE_NAMES = ("-y", "+x", "+y", "-x")  # the four labelled side faces, in atlas order


def stereo_mount() -> np.ndarray:
    """``T_e_l``: the left camera's nominal pose in the hand frame: 6 cm beside the fingers
    (hand -x, below them in the image's sense: image y = -hand x), 3 cm along the approach
    axis, optical axis along the approach axis (hand +z), image x along the fingers' motion
    axis (hand +y), the head centred on the hand's axis (left camera at hand y = -3 cm).
    Below: when the camera faces an upright object square-on, the hand stays above it,
    clear of the support."""
    R = np.column_stack([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return make_T(R, [-0.06, -BASELINE_M / 2, 0.03])


def nominal_T_l_r() -> np.ndarray:
    """``T_l_r``: the right camera ``BASELINE_M`` along the left one's +x, parallel."""
    return make_T(np.eye(3), [BASELINE_M, 0.0, 0.0])


@dataclass
class Errors:
    """Standard deviations of the injected errors (see the module docstring)."""

    joint_sd_deg: float = 0.3
    handeye_sd_m: float = 0.002
    handeye_sd_deg: float = 0.5
    stereo_sd_m: float = 0.0003
    stereo_sd_deg: float = 0.1

    def draw(self, seed: int) -> dict:
        rng = np.random.default_rng([seed, 3])

        def pose(sd_m: float, sd_deg: float) -> np.ndarray:
            w = np.radians(rng.normal(0, sd_deg, 3))
            return make_T(rotation_exp(w), rng.normal(0, sd_m, 3))

        return {
            "joint_offsets_rad": np.radians(rng.normal(0, self.joint_sd_deg, 7)),
            "dT_handeye": pose(self.handeye_sd_m, self.handeye_sd_deg),
            "dT_stereo": pose(self.stereo_sd_m, self.stereo_sd_deg),
        }


@dataclass
class G2FObject:
    """One labelled box: ``label`` picks its four face textures; ``support`` high, low or
    floor; ``pose`` upright or lying; ``xy_m`` offset from the support's centre; yaw."""

    label: int
    support: str = "high"
    pose: str = "upright"
    xy_m: tuple = (0.0, 0.0)
    yaw_deg: float = 180.0


@dataclass
class G2FScene:
    objects: list
    target: int = 0
    start: int = 0
    error_seed: int = 0
    errors: Errors = field(default_factory=Errors)
    base_m: float = BASE_HEIGHT_M  # the lift: the arm base's height above the floor

    @staticmethod
    def load(path: str | Path) -> G2FScene:
        """A scene from JSON: {"objects": [{"label", "support", "pose", "xy_m",
        "yaw_deg"}], "target", "start", "error_seed", "errors": {...}}; ValueError names a
        bad field."""
        d = json.loads(Path(path).read_text())
        return G2FScene.from_dict(d)

    @staticmethod
    def from_dict(d: dict) -> G2FScene:
        objs = []
        for i, o in enumerate(d.get("objects", [])):
            ob = G2FObject(**o)
            if ob.support not in SUPPORTS_M:
                raise ValueError(f"objects[{i}].support: expected high, low or floor")
            if ob.pose not in ("upright", "lying"):
                raise ValueError(f"objects[{i}].pose: expected upright or lying")
            objs.append(ob)
        if not objs:
            raise ValueError("objects: the scene has none")
        errs = Errors(**d.get("errors", {}))
        base = float(d.get("base_m", BASE_HEIGHT_M))
        if not 0.1 <= base <= 0.9:
            raise ValueError(f"base_m: the lift's range is 0.1-0.9 m, got {base}")
        return G2FScene(
            objs, int(d.get("target", 0)), int(d.get("start", 0)), int(d.get("error_seed", 0)),
            errs, base,
        )  # fmt: skip


def rotation_exp(w: np.ndarray) -> np.ndarray:
    """Rodrigues: the rotation of axis-angle ``w`` (rad)."""
    import cv2 as _cv2

    return _cv2.Rodrigues(np.asarray(w, float).reshape(3, 1))[0]


def rotation_log(R: np.ndarray) -> np.ndarray:
    """The axis-angle (rad) of rotation ``R``."""
    return cv2.Rodrigues(np.asarray(R, float))[0].ravel()


def face_texture(label: int, face: int) -> np.ndarray:
    """The grey label of face ``face`` of object ``label`` (a 320 x 240 procedural
    texture; distinct seeds per object and face), from the texture source the rig was
    given (:data:`LABELS`)."""
    if LABELS["fn"] is None:
        raise RuntimeError("set camproj.sim.g2f_rig.LABELS['fn'] (a seed -> texture function)")
    return LABELS["fn"](1000 + 10 * label + face)


# The procedural label generator (camproj.g2f.synthetic.textured_template, set by the
# session that opens the rig: the simulator does not import the domain packages)
LABELS: dict = {"fn": None}


def _atlas_png(label: int) -> str:
    path = Path(tempfile.gettempdir()) / "camproj-assets" / f"g2f-atlas-{label}.png"
    if not path.exists():
        faces = [face_texture(label, f) for f in range(4)]
        top = np.full((240, 320), 150, np.uint8)
        atlas = np.hstack(faces + [top])  # 5 tiles in a row
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.png")
        cv2.imwrite(str(tmp), cv2.cvtColor(atlas, cv2.COLOR_GRAY2BGR))
        os.replace(tmp, path)
    return str(path)


def _box_obj(size: tuple) -> str:
    """An OBJ box of ``size`` whose four side faces map to atlas tiles 0-3 (upright in
    each tile: the texture's top row at the box's top) and top/bottom to tile 4."""
    sx, sy, sz = (s / 2 for s in size)
    name = f"g2f-box-{size[0]:.3f}-{size[1]:.3f}-{size[2]:.3f}.obj"
    path = Path(tempfile.gettempdir()) / "camproj-assets" / name
    if path.exists():
        return str(path)
    # side faces seen from outside, corners (left-bottom, right-bottom, right-top, left-top)
    sides = [
        ([-sx, -sy], [sx, -sy], (0, -1, 0)),  # -y face: left at -x
        ([sx, -sy], [sx, sy], (1, 0, 0)),
        ([sx, sy], [-sx, sy], (0, 1, 0)),
        ([-sx, sy], [-sx, -sy], (-1, 0, 0)),
    ]
    v, vt, vn, f = [], [], [], []
    for k, (a, b, n) in enumerate(sides):
        quad = [(*a, -sz), (*b, -sz), (*b, sz), (*a, sz)]
        u0, u1 = k / 5, (k + 1) / 5
        uvs = [(u0, 0.0), (u1, 0.0), (u1, 1.0), (u0, 1.0)]
        base = len(v)
        v += quad
        vt += uvs
        vn.append(n)
        i = [base + 1 + j for j in range(4)]
        nn = len(vn)
        f.append((i[0], i[1], i[2], nn))
        f.append((i[0], i[2], i[3], nn))
    for zs, n in ((sz, (0, 0, 1)), (-sz, (0, 0, -1))):
        quad = [(-sx, -sy, zs), (sx, -sy, zs), (sx, sy, zs), (-sx, sy, zs)]
        if zs < 0:
            quad = quad[::-1]
        base = len(v)
        v += quad
        vt += [(0.8, 0.0), (1.0, 0.0), (1.0, 1.0), (0.8, 1.0)]
        vn.append(n)
        i = [base + 1 + j for j in range(4)]
        nn = len(vn)
        f += [(i[0], i[1], i[2], nn), (i[0], i[2], i[3], nn)]
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
    lines += [f"vt {a:.6f} {b:.6f}" for a, b in vt]
    lines += [f"vn {a} {b} {c}" for a, b, c in vn]
    lines += [f"f {a}/{a}/{n} {b}/{b}/{n} {c}/{c}/{n}" for a, b, c, n in f]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, path)
    return str(path)


def face_frame(face: int) -> np.ndarray:
    """``T_o_f``: face ``face``'s frame in the box frame: origin at the face centre, z out
    of the face, y down the texture (the box's -z), x = y x z."""
    sx, sy, _ = (s / 2 for s in BOX_SIZE_M)
    n = [(0, -1, 0), (1, 0, 0), (0, 1, 0), (-1, 0, 0)][face]
    c = np.array(n, float) * [sx, sy, 0]
    z = np.array(n, float)
    y = np.array([0.0, 0.0, -1.0])
    x = np.cross(y, z)
    return make_T(np.column_stack([x, y, z]), c)


def template_camera_pose(face: int, standoff_m: float) -> np.ndarray:
    """``T_o_c*``: the template viewpoint of a face: the left camera ``standoff_m`` out
    along the face normal, looking at the face centre, image x along the texture rows."""
    T_o_f = face_frame(face)
    R = T_o_f[:3, :3] @ np.diag([-1.0, 1.0, -1.0])  # look back at the face, y still down
    return make_T(R, T_o_f[:3, 3] + T_o_f[:3, 2] * standoff_m)


class KinematicModel:
    """The arm's model: a kinematic Panda in its own PyBullet client, set to the encoder
    readings for forward kinematics and the Jacobian (what a controller computes from its
    model; with joint offsets it differs from the true arm)."""

    def __init__(self, base_xyz: tuple, base_quat: tuple) -> None:
        self.client = pb.connect(pb.DIRECT)
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
        self.uid = pb.loadURDF(
            "franka_panda/panda.urdf", list(base_xyz), list(base_quat), useFixedBase=True,
            physicsClientId=self.client,
        )  # fmt: skip

    def set(self, q: np.ndarray, finger_m: float) -> None:
        for j, qj in zip(ARM_JOINTS, q):
            pb.resetJointState(self.uid, j, float(qj), physicsClientId=self.client)
        for j in FINGER_JOINTS:
            pb.resetJointState(self.uid, j, finger_m, physicsClientId=self.client)

    def hand_pose(self) -> np.ndarray:
        s = pb.getLinkState(self.uid, HAND_LINK, computeForwardKinematics=True,
                            physicsClientId=self.client)  # fmt: skip
        return make_T(np.reshape(pb.getMatrixFromQuaternion(s[5]), (3, 3)), s[4])

    def link_points(self, q: np.ndarray, finger_m: float) -> np.ndarray:
        """(n_links, 3) origins of every link of the model at joints ``q`` (the arm frame)."""
        self.set(q, finger_m)
        n = pb.getNumJoints(self.uid, physicsClientId=self.client)
        return np.array([
            pb.getLinkState(self.uid, j, computeForwardKinematics=True,
                            physicsClientId=self.client)[4]
            for j in range(n)
        ])  # fmt: skip

    def jacobian(self, q: np.ndarray, finger_m: float) -> np.ndarray:
        qq = list(q) + [finger_m, finger_m]
        z = [0.0] * len(qq)
        lin, ang = pb.calculateJacobian(self.uid, HAND_LINK, [0.0, 0.0, 0.0], qq, z, z,
                                        physicsClientId=self.client)  # fmt: skip
        return np.vstack([np.asarray(lin)[:, :7], np.asarray(ang)[:, :7]])

    def close(self) -> None:
        pb.disconnect(self.client)


class G2FArm(SimArm):
    """:class:`SimArm` whose encoders read the true joints plus fixed offsets; forward
    kinematics and the Jacobian come from the arm's model at the readings."""

    def __init__(self, world: G2FWorld, offsets_rad: np.ndarray) -> None:
        super().__init__(world)
        self.offsets_rad = np.asarray(offsets_rad, float)
        # the mount as configured (getBasePositionAndOrientation gives the base's centre
        # of mass, not the URDF origin)
        self.model = KinematicModel((0.0, 0.0, world.base_m), (0.0, 0.0, 0.0, 1.0))
        self.base_height_m = world.base_m  # the lift's setting (known to the controller)

    def true_joint_positions(self) -> np.ndarray:
        return super().joint_positions()

    def joint_positions(self) -> np.ndarray:
        return self.true_joint_positions() + self.offsets_rad

    def command_joint_velocities(self, qdot_rad_s: np.ndarray, dt_s: float) -> None:
        q_read = self.joint_positions
        self.joint_positions = self.true_joint_positions  # integrate from the true joints
        try:
            super().command_joint_velocities(qdot_rad_s, dt_s)
        finally:
            self.joint_positions = q_read

    def stop(self) -> None:
        self.world.hold_arm(self.uid, self.true_joint_positions(), self._finger_m)

    def move_to(self, q_rad: np.ndarray, settle_steps: int = 30) -> None:
        """Go to the configuration whose encoder reading is ``q_rad``."""
        super().move_to(np.asarray(q_rad, float) - self.offsets_rad, settle_steps)

    def reset_to(self, q_rad: np.ndarray, settle_steps: int = 30) -> None:
        """Trial set-up: the configuration whose encoder reading is ``q_rad``, at rest."""
        super().reset_to(np.asarray(q_rad, float) - self.offsets_rad, settle_steps)

    def hand_pose(self) -> np.ndarray:
        self.model.set(self.joint_positions(), self._finger_m)
        return self.model.hand_pose()

    def jacobian(self) -> np.ndarray:
        return self.model.jacobian(self.joint_positions(), self._finger_m)

    def link_points(self, q_rad: np.ndarray) -> np.ndarray:
        """The link origins (n, 3) of the arm's model at the encoder reading ``q_rad``: what
        a controller computes from its model (the floor is z = 0 of the arm frame, the lift's
        height being a known setting), for the gross motion's path check."""
        return self.model.link_points(np.asarray(q_rad, float), self._finger_m)

    def inverse_kinematics(
        self, T_a_e: np.ndarray, seeds: list[np.ndarray] | None = None, roomiest: bool = False
    ) -> np.ndarray | None:
        """Encoder-space joints whose model pose reaches ``T_a_e`` within 5 mm and 1°:
        PyBullet's IK on the arm's model (not the true arm), from each of ``seeds``
        (default: the present reading), the first solution inside the limits."""
        m = self.model
        for seed in seeds if seeds is not None else [self.joint_positions()]:
            q = np.asarray(seed, float)
            for _ in range(3):
                m.set(q, self._finger_m)
                q = np.array(
                    pb.calculateInverseKinematics(
                        m.uid, HAND_LINK, T_a_e[:3, 3].tolist(), list(quat_from_R(T_a_e[:3, :3])),
                        lowerLimits=self.lower_rad.tolist(), upperLimits=self.upper_rad.tolist(),
                        jointRanges=(self.upper_rad - self.lower_rad).tolist(),
                        restPoses=list(q), maxNumIterations=200, physicsClientId=m.client,
                    )[:7]
                )  # fmt: skip
            if np.any(q < self.lower_rad) or np.any(q > self.upper_rad):
                continue
            m.set(q, self._finger_m)
            got = m.hand_pose()
            if np.linalg.norm(got[:3, 3] - T_a_e[:3, 3]) <= 0.005 and (
                np.degrees(np.linalg.norm(rotation_log(got[:3, :3].T @ T_a_e[:3, :3]))) <= 1.0
            ):
                return q
        return None

    def true_hand_pose(self) -> np.ndarray:
        return self.world.link_pose(self.uid, HAND_LINK)


class G2FWorld:
    """One PyBullet client with the wheelchair-mounted Panda, the supports and the boxes
    (duck-types the parts of :class:`SimWorld` that :class:`SimArm` uses)."""

    hold_arm = SimWorld.hold_arm
    step = SimWorld.step
    link_pose = SimWorld.link_pose

    def __init__(self, scene: G2FScene, renderer: str | None = None) -> None:
        self.scene = scene
        self.base_m = scene.base_m
        self.version = 0
        self.steps_total = 0  # SimWorld.step's clock and hooks (the sensor models' histories)
        self.step_hooks: list = []
        # what SimArm reads of a world's rig configuration: the arm's mounting, and ideal
        # sensor models (this rig injects its own, documented errors: G2FErrors)
        self.rig = replace(
            RigConfig(), arm_base_table=(0.0, 0.0, self.base_m), arm_base_yaw_deg=0.0
        ).with_sensors("ideal")
        self.client = c = pb.connect(pb.DIRECT)
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setTimeStep(1.0 / 240.0, physicsClientId=c)
        # TinyRenderer unless told: PyBullet's EGL plugin drew these boxes untextured here
        self.renderer = Renderer(c, renderer or "tiny")
        floor = pb.loadURDF("plane.urdf", [0, 0, 0], physicsClientId=c)
        pb.changeVisualShape(floor, -1, rgbaColor=[0.45, 0.42, 0.4, 1], textureUniqueId=-1,
                             physicsClientId=c)  # fmt: skip
        for name in ("high", "low"):
            self._support(SUPPORT_XY[name], SUPPORTS_M[name])
        # a seat block under the arm's base (the wheelchair)
        half = [0.2, 0.2, self.base_m / 2]
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.2, 0.2, 0.22, 1],
                                   physicsClientId=c)  # fmt: skip
        pb.createMultiBody(0, -1, vis, basePosition=[-0.25, 0, self.base_m / 2],
                           physicsClientId=c)  # fmt: skip
        self.arm_uid = pb.loadURDF(
            "franka_panda/panda.urdf", [0, 0, self.base_m], [0, 0, 0, 1], useFixedBase=True,
            physicsClientId=c,
        )  # fmt: skip
        self.object_uids = [self._spawn(o) for o in scene.objects]
        self.step(240)

    def _support(self, xy: tuple, height_m: float) -> int:
        c = self.client
        half = [SUPPORT_SIZE[0] / 2, SUPPORT_SIZE[1] / 2, height_m / 2]
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.62, 0.55, 0.45, 1],
                                   physicsClientId=c)  # fmt: skip
        return pb.createMultiBody(0, col, vis, basePosition=[xy[0], xy[1], height_m / 2],
                                  physicsClientId=c)  # fmt: skip

    def object_T(self, o: G2FObject) -> np.ndarray:
        """The box's spawn pose in the world frame."""
        sx, sy, sz = BOX_SIZE_M
        R = rotation_exp(np.array([0, 0, np.radians(o.yaw_deg)]))
        if o.pose == "lying":  # on its -y face (the big label face up? no: the +y one down)
            R = R @ rotation_exp(np.array([-np.pi / 2, 0, 0]))  # -y face turns up
            h = sy / 2
        else:
            h = sz / 2
        cx, cy = SUPPORT_XY[o.support]
        return make_T(R, [cx + o.xy_m[0], cy + o.xy_m[1], SUPPORTS_M[o.support] + h + 0.001])

    def _spawn(self, o: G2FObject) -> int:
        c = self.client
        T = self.object_T(o)
        half = [s / 2 for s in BOX_SIZE_M]
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = pb.createVisualShape(pb.GEOM_MESH, fileName=_box_obj(BOX_SIZE_M),
                                   rgbaColor=[1, 1, 1, 1], physicsClientId=c)  # fmt: skip
        uid = pb.createMultiBody(0.15, col, vis, basePosition=T[:3, 3].tolist(),
                                 baseOrientation=list(quat_from_R(T[:3, :3])),
                                 physicsClientId=c)  # fmt: skip
        tex = pb.loadTexture(_atlas_png(o.label), physicsClientId=c)
        pb.changeVisualShape(uid, -1, textureUniqueId=tex, physicsClientId=c)
        pb.changeDynamics(uid, -1, lateralFriction=1.0, physicsClientId=c)
        return uid

    def close(self) -> None:
        self.renderer.close()
        pb.disconnect(self.client)


class G2FTruth:
    """Simulator truth for :mod:`camproj.eval.g2f` only."""

    def __init__(self, rig: G2FRig) -> None:
        self._rig = rig

    def T_w_o(self, i: int) -> np.ndarray:
        return self._rig.world.link_pose(self._rig.world.object_uids[i], -1)

    def T_w_l(self) -> np.ndarray:
        return self._rig.stereo.true_T_w_l()

    def label(self, i: int) -> int:
        return self._rig.world.scene.objects[i].label

    def n_objects(self) -> int:
        return len(self._rig.world.object_uids)

    def injected(self) -> dict:
        return {k: np.asarray(v).tolist() for k, v in self._rig.injected.items()}


class G2FRig:
    """The seed-003 rig: ``stereo`` (:class:`camproj.rig.protocols.StereoCamera`),
    ``arm``, ``gripper``; ``truth`` for the evaluators only."""

    def __init__(self, scene: G2FScene, renderer: str | None = None) -> None:
        self.world = G2FWorld(scene, renderer)
        self.injected = scene.errors.draw(scene.error_seed)
        self.arm = G2FArm(self.world, self.injected["joint_offsets_rad"])
        self.gripper = SimGripper(self.arm)
        w, h = STEREO_PX
        intr = Intrinsics.from_hfov(w, h, STEREO_HFOV_DEG)
        T_e_l_true = stereo_mount() @ self.injected["dT_handeye"]
        T_l_r_true = nominal_T_l_r() @ self.injected["dT_stereo"]
        self.stereo = SimStereoCamera(
            self.world.renderer, lambda: self.arm.true_hand_pose(), intr, T_e_l_true,
            T_l_r_true, nominal_T_e_l=stereo_mount(), nominal_T_l_r=nominal_T_l_r(),
        )  # fmt: skip
        self.truth = G2FTruth(self)
        # set up at the start pose (a motion there from the URDF's zero pose swept the
        # arm through the floor with the lift lowered)
        self.arm.reset_to(self.start_configuration(scene.start))

    def start_configuration(self, k: int) -> np.ndarray:
        """Start pose ``k`` (a real WMRA's taught home poses): the left camera 0.34 m back
        from the target support's centre toward the arm and 0.22 m above it (the floor too,
        since the lift lowers the arm: from 0.35 m above, the upright box's front face was
        seen at 54° and gave 14 stereo points; tuning seed 10020), looking at a point 8 cm
        above the support's centre; k = 1, 2 turn the
        back-off direction 10° either way about the vertical. Encoder-space joints."""
        o = self.world.scene.objects[self.world.scene.target]
        cx, cy = SUPPORT_XY[o.support]
        top = SUPPORTS_M[o.support]
        centre = np.array([cx, cy, top + 0.08])
        d = centre[:2] / np.linalg.norm(centre[:2])
        a = np.radians((0.0, 10.0, -10.0)[k % 3])
        dd = np.array([np.cos(a) * d[0] - np.sin(a) * d[1], np.sin(a) * d[0] + np.cos(a) * d[1]])
        back, up = START_BACK_UP_M.get(o.support, (0.34, 0.22))
        eye = centre - np.array([*dd * back, 0.0]) + [0, 0, up]
        T_w_e = look_at(eye, centre, up=(0.0, 0.0, 1.0)) @ inv_T(stereo_mount())
        home = np.array([0, -0.3, 0, -2.0, 0, 1.9, 0.8])
        seeds = [home, *self.arm.ik_seeds(24)]
        if o.support == "floor":  # first the ready pose turned toward the floor patch
            facing = home.copy()
            facing[0] = np.clip(np.arctan2(cy, cx), self.arm.lower_rad[0], self.arm.upper_rad[0])
            seeds.insert(0, facing)
        q = self.arm.inverse_kinematics(T_w_e, seeds=seeds)
        return q if q is not None else home

    def wait(self, duration_s: float) -> None:
        self.world.step(max(1, int(round(duration_s * 240))))

    def close(self) -> None:
        self.arm.model.close()
        self.world.close()

    def __enter__(self) -> G2FRig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def render_templates(labels: list, standoff_m: float, renderer: str | None = None) -> list[dict]:
    """The template database's object views (seed 003 §III-B: "templates exist in a large
    image database"): each labelled side face of each box seen square-on from
    ``standoff_m`` by the left camera's intrinsics (:func:`template_camera_pose`), the
    background blanked to grey 128 by the render's segmentation (a template shows the
    object alone). Each entry: label, face, image (grey uint8), T_o_c (the template
    viewpoint in the box frame), grasp_c_m (the box centre in that camera's frame: where
    the database says to grasp from this view)."""
    c = pb.connect(pb.DIRECT)
    try:
        rend = Renderer(c, renderer or "tiny")
        w, h = STEREO_PX
        intr = Intrinsics.from_hfov(w, h, STEREO_HFOV_DEG)
        out = []
        half = [s / 2 for s in BOX_SIZE_M]
        for label in labels:
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
            vis = pb.createVisualShape(pb.GEOM_MESH, fileName=_box_obj(BOX_SIZE_M),
                                       rgbaColor=[1, 1, 1, 1], physicsClientId=c)  # fmt: skip
            uid = pb.createMultiBody(0, col, vis, basePosition=[0, 0, 0], physicsClientId=c)
            tex = pb.loadTexture(_atlas_png(label), physicsClientId=c)
            pb.changeVisualShape(uid, -1, textureUniqueId=tex, physicsClientId=c)
            for face in range(4):
                T_o_c = template_camera_pose(face, standoff_m)
                v = rend.render(T_o_c, intr)
                grey = v.rgb.mean(axis=2).round().astype(np.uint8)
                grey[v.segmentation != uid] = 128
                out.append({
                    "label": int(label), "face": face, "image": grey, "T_o_c": T_o_c,
                    "grasp_c_m": inv_T(T_o_c)[:3, 3],
                })  # fmt: skip
            pb.removeBody(uid, physicsClientId=c)
        rend.close()
        return out
    finally:
        pb.disconnect(c)
