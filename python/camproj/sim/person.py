"""A simulated person walking up to the table and reaching into the arm's workspace, and
the safety sensor that measures them (the cell's protective-field sensor).

The person is three capsules (torso, upper arm, forearm) and a sphere (the hand) on a
seeded path in the table frame (z up, the table top at z = 0; the person stands at the
right of the table, +x, :mod:`camproj.sim.rig_config`): from ``start_s`` they walk in
along -x to the table's edge, then reach the hand toward a point above the workspace and
hold it there. The geometry is the simulator's truth (:meth:`PersonModel.distance_m`,
read by :mod:`camproj.eval` only); the system sees the person through
:class:`SimSafetySensor` alone: points on the body's surface, noisy, scanned at a fixed
rate and delivered late.
"""

from __future__ import annotations

import numpy as np

from camproj.rig.protocols import SafetyScan
from camproj.sim.world import PHYSICS_HZ, SimWorld

TORSO_RADIUS_M = 0.17
UPPER_ARM_RADIUS_M = 0.05
FOREARM_RADIUS_M = 0.04
HAND_RADIUS_M = 0.05
TABLE_EDGE_X_M = 0.75  # where the torso's axis stops: its front 0.58 m from the table centre
START_X_M = 1.8  # where the person starts, off the cell


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of each point of ``p`` (N, 3) to the segment a-b."""
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


class PersonModel:
    """A person on a seeded path (the simulator's truth of the person fault).

    Parameters
    ----------
    seed : int
        Draws the path: the lateral position (y in [-0.3, 0.3] m), the walking speed
        (1.0-1.4 m/s), the reach target (above the workspace) and the hand's speed
        (1.0-1.6 m/s, below ISO 13855's 2.0 m/s that the separation distance assumes).
    start_s : float
        Time (the rig's clock, s) at which the person starts walking in.
    reach_a_m : (3,) array
        The point the hand reaches for, before the seeded offset (table frame, m).
    """

    def __init__(self, seed: int, start_s: float, reach_a_m: np.ndarray) -> None:
        rng = np.random.default_rng([int(seed), 17])
        self.start_s = float(start_s)
        self.y_m = float(rng.uniform(-0.3, 0.3))
        self.walk_m_s = float(rng.uniform(1.0, 1.4))
        self.hand_m_s = float(rng.uniform(1.0, 1.6))
        self.reach_a_m = np.asarray(reach_a_m, dtype=float) + [
            rng.uniform(0.0, 0.1),
            rng.uniform(-0.08, 0.08),
            rng.uniform(0.05, 0.2),
        ]
        self.walk_s = (START_X_M - TABLE_EDGE_X_M) / self.walk_m_s

    def _torso_x(self, t_s: float) -> float:
        dt = t_s - self.start_s
        return max(TABLE_EDGE_X_M, START_X_M - self.walk_m_s * max(dt, 0.0))

    def parts(self, t_s: float) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """The body at time ``t_s``: (a, b, radius) capsules in the table frame (a sphere
        has a = b). Before ``start_s`` the person stands off the cell at ``START_X_M``."""
        x = self._torso_x(t_s)
        hip = np.array([x, self.y_m, -0.4])
        neck = np.array([x, self.y_m, 0.55])
        shoulder = np.array([x - 0.05, self.y_m - 0.2, 0.45])
        rest = shoulder + [-0.25, 0.0, -0.35]  # the hand at the side, a little forward
        reach_t = t_s - self.start_s - self.walk_s
        if reach_t <= 0.0:
            hand = rest
        else:
            d = self.reach_a_m - rest
            n = float(np.linalg.norm(d))
            hand = rest + d * min(1.0, self.hand_m_s * reach_t / max(n, 1e-9))
        # the elbow: halfway, sagging down (a two-link arm without a solver)
        elbow = 0.5 * (shoulder + hand) + [0.0, -0.05, -0.1]
        return [
            (hip, neck, TORSO_RADIUS_M),
            (shoulder, elbow, UPPER_ARM_RADIUS_M),
            (elbow, hand, FOREARM_RADIUS_M),
            (hand, hand, HAND_RADIUS_M),
        ]

    def distance_m(self, points_table_m: np.ndarray, t_s: float) -> np.ndarray:
        """True distance (m) from each point (N, 3, table frame) to the body's surface."""
        p = np.atleast_2d(np.asarray(points_table_m, dtype=float))
        d = [_segment_distance(p, a, b) - r for a, b, r in self.parts(t_s)]
        return np.min(d, axis=0)

    def surface_points(self, t_s: float, per_part: int = 24) -> np.ndarray:
        """Points spread on the body's surface at ``t_s`` (what a range sensor returns:
        a fixed pattern of rays hitting the body), (M, 3) table frame."""
        out = []
        k = np.arange(per_part)
        # a Fibonacci pattern of directions, the same for every part
        z = 1.0 - 2.0 * (k + 0.5) / per_part
        phi = k * np.pi * (3.0 - np.sqrt(5.0))
        dirs = np.column_stack(
            [np.sqrt(1 - z**2) * np.cos(phi), np.sqrt(1 - z**2) * np.sin(phi), z]
        )
        for a, b, r in self.parts(t_s):
            s = (k % 5) / 4.0
            out.append(a + s[:, None] * (b - a) + r * dirs)
        return np.vstack(out)


class SimSafetySensor:
    """A 3-D protective-field safety sensor over the cell (a ToF safety camera):
    implements :class:`camproj.rig.protocols.SeparationSensor`.

    Every ``period_s`` it scans the person's body (:meth:`PersonModel.surface_points`),
    each point displaced by Gaussian noise of ``noise_m`` per axis; :meth:`read` returns
    the newest scan whose result has arrived, ``latency_s`` after it was taken. With no
    person (``person`` None, or before they enter the monitored volume, |x| < 2 m) the
    scan is empty. Scan k draws its noise from the stream ``(sensor_seed, 23, k)``.
    """

    period_s = 1.0 / 30.0
    latency_s = 0.04
    noise_m = 0.01

    def __init__(self, world: SimWorld, sensor_seed: int = 0) -> None:
        self.world = world
        self.sensor_seed = sensor_seed
        self.person: PersonModel | None = None

    def now_s(self) -> float:
        return self.world.steps_total / PHYSICS_HZ

    def read(self) -> SafetyScan:
        k = int(np.floor((self.now_s() - self.latency_s) / self.period_s))
        t = k * self.period_s
        pts = np.zeros((0, 3))
        if self.person is not None and k >= 0:
            pts = self.person.surface_points(t)
            rng = np.random.default_rng([self.sensor_seed, 23, k])
            pts = pts + self.noise_m * rng.standard_normal(pts.shape)
            pts = pts[np.abs(pts[:, 0]) < 2.0]
        return SafetyScan(t, pts, self.period_s, self.latency_s)
