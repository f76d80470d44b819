"""Rendered stereo views of the seed-003 boxes for the g2f-stereo and g2f-recognition
studies (issue #16): the supports and labelled boxes of :mod:`camproj.sim.g2f_rig`,
without the arm, seen by a free stereo head placed where a study asks.

The studies measure the vision (Eq. 3 depths, the filters, the voting, recognition, the
decomposition's choice) at poses an arm could not all reach (0.4-1.2 m from a box on the
floor or the high table), so the head is placed directly instead of driven there; the
arm is left out of these worlds so that it does not occlude the views. What the head
gets wrong is what the rig's head gets wrong: the right camera's true pose in the left
one carries the injected stereo-extrinsic error (:class:`camproj.sim.g2f_rig.Errors`,
N(0, 0.3 mm) and N(0, 0.1°) per axis, seeded), the system gets the nominal one; each
grey image gets sensor noise N(0, ``noise_dn``) (2 DN by default, seeded per capture).

Lighting (:class:`LitRenderer`): TinyRenderer's light direction, ambient and diffuse
coefficients per view, so a query after the gross motion is lit unlike its template.

Truth (the settled box poses, depth maps, the user's point of interest) is for the
studies' evaluators (:mod:`camproj.eval.g2f_studies`) and for simulating the user.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as pb
import pybullet_data

from camproj.frames import inv_T, look_at, make_T
from camproj.rig.protocols import Intrinsics
from camproj.sim.devices import SimStereoCamera
from camproj.sim.g2f_rig import (
    STEREO_HFOV_DEG,
    STEREO_PX,
    SUPPORTS_M,
    Errors,
    G2FObject,
    G2FScene,
    G2FWorld,
    face_frame,
    nominal_T_l_r,
    rotation_exp,
)
from camproj.sim.render import Renderer
from camproj.sim.rig_config import RigConfig

DEFAULT_LIGHT = {"direction": (0.3, -0.4, 1.0), "ambient": 0.65, "diffuse": 0.35}


class LitRenderer(Renderer):
    """:class:`Renderer` whose light is set per view (``light``: direction, ambient,
    diffuse; the rig's renderer uses :data:`DEFAULT_LIGHT` always)."""

    def __init__(self, client: int, choice: str | None = "tiny") -> None:
        super().__init__(client, choice)
        self.light = dict(DEFAULT_LIGHT)

    def _get_image(self, T_table_view, intr, renderer, offset, flags=None):  # noqa: ANN001, ANN202
        from camproj.sim.render import _gl, projection_matrix, view_matrix

        return pb.getCameraImage(
            intr.width, intr.height, viewMatrix=_gl(view_matrix(T_table_view)),
            projectionMatrix=_gl(projection_matrix(intr, pixel_offset=offset)),
            renderer=renderer, shadow=0, lightDirection=list(self.light["direction"]),
            lightAmbientCoeff=float(self.light["ambient"]),
            lightDiffuseCoeff=float(self.light["diffuse"]), lightSpecularCoeff=0.02,
            flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX if flags is None else flags,
            physicsClientId=self.client,
        )  # fmt: skip


class ViewWorld(G2FWorld):
    """The g2f rig's floor, high and low tables and boxes (no arm, no seat), its boxes
    replaced per view by :meth:`set_objects` (one PyBullet client kept for a study)."""

    def __init__(self) -> None:  # noqa: D107 - G2FWorld's setup without the arm
        self.scene = G2FScene([G2FObject(0)])
        self.version = 0
        self.steps_total = 0
        self.step_hooks: list = []
        self.rig = RigConfig().with_sensors("ideal")
        self.client = c = pb.connect(pb.DIRECT)
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setTimeStep(1.0 / 240.0, physicsClientId=c)
        self.renderer = LitRenderer(c, "tiny")
        floor = pb.loadURDF("plane.urdf", [0, 0, 0], physicsClientId=c)
        pb.changeVisualShape(floor, -1, rgbaColor=[0.45, 0.42, 0.4, 1], textureUniqueId=-1,
                             physicsClientId=c)  # fmt: skip
        from camproj.sim.g2f_rig import SUPPORT_XY

        for name in ("high", "low"):
            self._support(SUPPORT_XY[name], SUPPORTS_M[name])
        self.object_uids: list[int] = []

    def set_objects(self, objects: list[G2FObject], settle_steps: int = 120) -> None:
        """Remove the boxes, spawn ``objects`` and let them settle."""
        for uid in self.object_uids:
            pb.removeBody(uid, physicsClientId=self.client)
        self.scene = G2FScene(list(objects))
        self.object_uids = [self._spawn(o) for o in objects]
        self.step(settle_steps)

    def T_w_o(self, i: int) -> np.ndarray:
        """Box ``i``'s settled pose (truth)."""
        return self.link_pose(self.object_uids[i], -1)


@dataclass
class StereoHead:
    """A free stereo head (the rig's cameras: 320 x 240 grey, 6 cm baseline, 60° hfov):
    ``camera`` is a :class:`SimStereoCamera` whose true right-camera pose carries the
    injected stereo error of ``error_seed``; ``place(T_w_l)`` sets the true left pose."""

    world: ViewWorld
    error_seed: int
    noise_dn: float = 2.0
    stereo_error_scale: float = 1.0  # x the rig's stereo-extrinsic error (0: none)

    def __post_init__(self) -> None:
        w, h = STEREO_PX
        self.intrinsics = Intrinsics.from_hfov(w, h, STEREO_HFOV_DEG)
        e, k = Errors(), self.stereo_error_scale
        self.injected = Errors(stereo_sd_m=e.stereo_sd_m * k,
                               stereo_sd_deg=e.stereo_sd_deg * k).draw(self.error_seed)  # fmt: skip
        self._T_w_l = np.eye(4)
        self.camera = SimStereoCamera(
            self.world.renderer, lambda: self._T_w_l, self.intrinsics, np.eye(4),
            nominal_T_l_r() @ self.injected["dT_stereo"], nominal_T_e_l=np.eye(4),
            nominal_T_l_r=nominal_T_l_r(),
        )  # fmt: skip
        self._rng = np.random.default_rng([self.error_seed, 17])

    def place(self, T_w_l: np.ndarray) -> None:
        self._T_w_l = np.asarray(T_w_l, float)

    def capture(self) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) grey uint8 with sensor noise."""
        out = []
        for im in self.camera.capture():
            noisy = im + self._rng.normal(0.0, self.noise_dn, im.shape)
            out.append(np.clip(noisy, 0, 255).round().astype(np.uint8))
        return out[0], out[1]

    # ---- truth, for the evaluators and the simulated user -----------------------------
    def true_T_w_l(self) -> np.ndarray:
        return self._T_w_l.copy()

    def true_T_w_r(self) -> np.ndarray:
        return self._T_w_l @ nominal_T_l_r() @ self.injected["dT_stereo"]

    def true_depth_left(self) -> np.ndarray:
        """The left view's metric z-depth (0: nothing)."""
        return self.world.renderer.render_depth(self._T_w_l, self.intrinsics)


def face_T_w(T_w_o: np.ndarray, face: int) -> np.ndarray:
    """``T_w_f``: face ``face``'s frame (centre, z out of the face) in the world."""
    return T_w_o @ face_frame(face)


def viewing_pose(
    target_w: np.ndarray, direction_w: np.ndarray, distance_m: float, roll_deg: float = 0.0
) -> np.ndarray:
    """``T_w_l``: the left camera ``distance_m`` from ``target_w`` along ``direction_w``
    (from the target toward the camera), looking at it, image top up (rolled by
    ``roll_deg`` about the optical axis)."""
    d = np.asarray(direction_w, float) / np.linalg.norm(direction_w)
    eye = np.asarray(target_w, float) + distance_m * d
    up = (0.0, 0.0, 1.0) if abs(d[2]) < 0.98 else (1.0, 0.0, 0.0)
    T = look_at(eye, target_w, up=up)
    return T @ make_T(rotation_exp(np.array([0, 0, np.radians(roll_deg)])), np.zeros(3))


def direction(h_w: np.ndarray, azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """A unit direction: the horizontal ``h_w`` turned by ``azimuth_deg`` about the vertical
    and raised by ``elevation_deg``."""
    h = np.array([h_w[0], h_w[1], 0.0])
    h /= np.linalg.norm(h)
    a, e = np.radians(azimuth_deg), np.radians(elevation_deg)
    ha = np.array([np.cos(a) * h[0] - np.sin(a) * h[1], np.sin(a) * h[0] + np.cos(a) * h[1], 0])
    return np.cos(e) * ha + np.array([0.0, 0.0, np.sin(e)])


def user_poi_px(T_w_l: np.ndarray, K: np.ndarray, point_w: np.ndarray) -> np.ndarray:
    """Where the user points: ``point_w`` (the face's centre) seen by the true left camera."""
    p = inv_T(T_w_l) @ np.append(np.asarray(point_w, float), 1.0)
    uv = K @ (p[:3] / p[2])
    return uv[:2]


def template_view(world: ViewWorld, head: StereoHead, i: int, T_w_c: np.ndarray) -> np.ndarray:
    """A template image of box ``i`` as :func:`camproj.sim.g2f_rig.render_templates` makes
    them (the left camera at ``T_w_c``, default light, no noise, everything but the box
    blanked to grey 128)."""
    rend = world.renderer
    light, rend.light = rend.light, dict(DEFAULT_LIGHT)
    try:
        v = rend.render(T_w_c, head.intrinsics)
    finally:
        rend.light = light
    grey = v.rgb.mean(axis=2).round().astype(np.uint8)
    grey[v.segmentation != world.object_uids[i]] = 128
    return grey


def perturbed_view(
    T_w_cstar: np.ndarray,
    centre_w: np.ndarray,
    tilt_deg: float,
    tilt_axis_rad: float,
    distance_m: float,
    roll_deg: float = 0.0,
    shift_m: tuple = (0.0, 0.0),
) -> np.ndarray:
    """``T_w_l`` near a template viewpoint ``T_w_cstar`` (what the gross motion leaves):
    the camera turned by ``tilt_deg`` about ``centre_w`` around the axis at
    ``tilt_axis_rad`` in the template image plane, ``distance_m`` from the centre, rolled by
    ``roll_deg`` about its optical axis and shifted by ``shift_m`` along the template's
    image x and y."""
    R0 = T_w_cstar[:3, :3]
    a = R0 @ np.array([np.cos(tilt_axis_rad), np.sin(tilt_axis_rad), 0.0])
    R = rotation_exp(a * np.radians(tilt_deg)) @ R0
    R = R @ rotation_exp(np.array([0.0, 0.0, np.radians(roll_deg)]))
    p = np.asarray(centre_w, float) - distance_m * R[:, 2] + R0[:, :2] @ np.asarray(shift_m)
    return make_T(R, p)


def random_light(rng: np.random.Generator) -> dict:
    """A lighting unlike the templates' (:data:`DEFAULT_LIGHT`): a direction in the upper
    hemisphere at least 17° above the horizon, ambient 0.45-0.8, diffuse 0.2-0.55."""
    while True:
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        if d[2] > 0.3:
            break
    return {"direction": tuple(d), "ambient": float(rng.uniform(0.45, 0.8)),
            "diffuse": float(rng.uniform(0.2, 0.55))}  # fmt: skip
