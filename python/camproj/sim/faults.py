"""Faults injected into a simulated grasp, at a set time on the rig's clock.

Each fault changes what the simulated world or one device does, never the domain code:

- ``person``: a :class:`~camproj.sim.person.PersonModel` walks in and reaches into the
  workspace; the rig's safety sensor sees them.
- ``object-moved``: the selected object is pushed ``OBJECT_PUSH_M`` across the table in a
  seeded direction (as by a person's hand; the person's body is left out of this fault so
  that the push's detection is tested on its own: with the person there the separation
  monitor stops the arm first).
- ``kinect-blocked``: something right in front of the Kinect's lens (a hand, a cloth):
  ``KINECT_BLOCKED_FRACTION`` of its image, centred, has no depth (closer than its
  minimum range) and near-black colour.
- ``wrist-black``: the wrist camera delivers all-black frames (a cable or power fault).
- ``wrist-frozen``: the wrist camera repeats its last frame (a stalled driver).
- ``encoder-jump``: one joint's encoder reading jumps by ``ENCODER_JUMP_RAD`` and stays
  off (a miscount).

Devices take the filter through their ``fault`` attribute (:mod:`camproj.sim.devices`);
the timed changes of the world run as a physics step hook.
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from camproj.rig.protocols import RGBDFrame
from camproj.sim.person import PersonModel
from camproj.sim.rig import SimRig
from camproj.sim.world import PHYSICS_HZ

FAULTS = ("person", "object-moved", "kinect-blocked", "wrist-black", "wrist-frozen", "encoder-jump")
OBJECT_PUSH_M = 0.06
KINECT_BLOCKED_FRACTION = 0.85
ENCODER_JUMP_RAD = 0.3


class FaultInjector:
    """Inject ``kind`` into ``rig`` (a :class:`camproj.sim.rig.SimRig`) ``at_s`` seconds
    after :meth:`arm` is called; ``seed`` draws what the fault's details need (the
    person's path, the push's direction, the encoder that jumps). ``target_uid``: the
    selected object's body (the object moved, the person's reach)."""

    def __init__(
        self, rig: SimRig, kind: str, at_s: float, seed: int = 0, target_uid: int | None = None
    ) -> None:
        if kind not in FAULTS:
            raise ValueError(f"fault: unknown {kind!r} ({', '.join(FAULTS)})")
        self.rig, self.kind, self.at_s, self.seed = rig, kind, float(at_s), int(seed)
        self.target_uid = target_uid
        self.rng = np.random.default_rng([self.seed, 31, FAULTS.index(kind)])
        self.t0_s: float | None = None
        self.injected_at_s: float | None = None  # since arm(), s
        self.person: PersonModel | None = None
        self._frozen: np.ndarray | None = None
        self._joint = int(self.rng.integers(0, 7))
        self._sign = float(self.rng.choice([-1.0, 1.0]))

    def now_s(self) -> float:
        return self.rig.world.steps_total / PHYSICS_HZ

    def active(self) -> bool:
        return self.t0_s is not None and self.now_s() - self.t0_s >= self.at_s

    def _mark(self) -> None:
        if self.injected_at_s is None:
            self.injected_at_s = round(self.now_s() - self.t0_s, 4)

    def arm(self) -> FaultInjector:
        """Start the fault's clock (the trial's start) and install it."""
        self.t0_s = self.now_s()
        rig = self.rig
        if self.kind == "person":
            reach = np.zeros(3)
            if self.target_uid is not None:
                reach = np.array(rig.truth.object_position(self.target_uid), dtype=float)
            self.person = PersonModel(self.seed, self.t0_s + self.at_s, reach)
            rig.safety.person = self.person
            self.injected_at_s = self.at_s
        elif self.kind == "object-moved":
            rig.world.step_hooks.append(self._push)
        elif self.kind == "kinect-blocked":
            rig.kinect.fault = self._kinect
        elif self.kind in ("wrist-black", "wrist-frozen"):
            rig.wrist.fault = self._wrist
        elif self.kind == "encoder-jump":
            rig.arm.fault = self._encoders
        return self

    def _push(self) -> None:
        if self.injected_at_s is not None or not self.active() or self.target_uid is None:
            return
        c = self.rig.world.client
        pos, orn = pb.getBasePositionAndOrientation(self.target_uid, physicsClientId=c)
        a = self.rng.uniform(0.0, 2.0 * np.pi)
        new = np.array(pos) + OBJECT_PUSH_M * np.array([np.cos(a), np.sin(a), 0.0])
        pb.resetBasePositionAndOrientation(self.target_uid, new.tolist(), orn, physicsClientId=c)
        self._mark()

    def _kinect(self, frame: RGBDFrame) -> RGBDFrame:
        if not self.active():
            return frame
        self._mark()
        H, W = frame.depth_m.shape
        ys, xs = np.mgrid[0:H, 0:W]
        r = np.sqrt(KINECT_BLOCKED_FRACTION / np.pi)  # a disc of that share of the unit area
        inside = ((xs - W / 2) / W) ** 2 + ((ys - H / 2) / H) ** 2 < r**2
        rgb, depth = frame.rgb.copy(), frame.depth_m.copy()
        rgb[inside] = (rgb[inside] * 0.08).astype(np.uint8)
        depth[inside] = 0.0
        return RGBDFrame(rgb=rgb, depth_m=depth, intrinsics=frame.intrinsics)

    def _wrist(self, img: np.ndarray) -> np.ndarray:
        if not self.active():
            self._frozen = img
            return img
        self._mark()
        if self.kind == "wrist-black":
            return np.zeros_like(img)
        return self._frozen.copy() if self._frozen is not None else img

    def _encoders(self, q: np.ndarray) -> np.ndarray:
        if not self.active():
            return q
        self._mark()
        q = np.array(q, dtype=float)
        q[self._joint] += self._sign * ENCODER_JUMP_RAD
        return q

    def record(self) -> dict:
        """The fault as ``grasp.json`` records it."""
        out = {
            "kind": self.kind,
            "at_s": self.at_s,
            "seed": self.seed,
            "injected_at_s": self.injected_at_s,
        }
        if self.kind == "encoder-jump":
            out["joint"] = self._joint + 1
            out["jump_rad"] = self._sign * ENCODER_JUMP_RAD
        if self.person is not None:
            out["person"] = {
                "y_m": round(self.person.y_m, 3),
                "walk_m_s": round(self.person.walk_m_s, 3),
                "hand_m_s": round(self.person.hand_m_s, 3),
            }
        return out
