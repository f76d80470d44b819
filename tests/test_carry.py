"""The carry's hand-over yaw (camproj.servo.deliver.carry_joints) on a synthetic arm."""

import numpy as np

from camproj.frames import make_T
from camproj.servo.deliver import carry_joints

LOWER = np.full(7, -2.8973)
UPPER = np.full(7, 2.8973)


def _margin(q: np.ndarray) -> float:
    return float(np.min(np.minimum(q - LOWER, UPPER - q) / (UPPER - LOWER)))


def _fake_ik(q7_at_zero_yaw: float, reach_rad: float = np.inf):
    """An arm whose flange joint alone turns the hand about the vertical (a top-down
    hand): q7 = q7_at_zero_yaw + the hand's yaw; None outside the limits or beyond
    ``reach_rad`` of yaw."""
    seen = []

    def ik(T_a_e: np.ndarray) -> np.ndarray | None:
        seen.append(T_a_e.copy())
        yaw = float(np.arctan2(T_a_e[1, 0], T_a_e[0, 0]))
        q = np.zeros(7)
        q[6] = q7_at_zero_yaw + yaw
        if abs(yaw) > reach_rad or q[6] < LOWER[6] or q[6] > UPPER[6]:
            return None
        return q

    return ik, seen


def test_carry_picks_the_turned_equivalent_with_joint_room():
    # the grasp leaves the flange joint 0.05 rad from its limit: carrying at the grasp's
    # yaw would keep it there; the chooser turns the held object by 180° instead
    T_e_t = make_T(np.eye(3), [0.0, 0.0, 0.1034])
    T_a_t = make_T(np.eye(3), [0.5, -0.2, 0.2])
    ik, seen = _fake_ik(2.85)
    q, yaw = carry_joints(T_a_t, np.array([0.38, 0.05, 0.30]), T_e_t, ik, _margin)
    assert np.isclose(abs(yaw), np.pi)
    # every pose asked for is at the hand-over point with the tool's axis unchanged
    for T in seen:
        T_a_t_asked = T @ T_e_t
        assert np.allclose(T_a_t_asked[:3, 3], [0.38, 0.05, 0.30])
        assert np.allclose(T_a_t_asked[:3, 2], [0.0, 0.0, 1.0])
    # the grasp's own yaw would leave the flange joint at 0.8 % of its range
    assert _margin(q) > 0.4 > 0.01 > _margin(ik(make_T(np.eye(3), [0.38, 0.05, 0.2])))


def test_carry_keeps_the_grasp_yaw_when_it_has_room_and_skips_unreachable():
    T_e_t = np.eye(4)
    T_a_t = make_T(np.eye(3), [0.5, 0.0, 0.2])
    ik, _ = _fake_ik(0.0)  # mid-range already: no turn
    q, yaw = carry_joints(T_a_t, np.array([0.4, 0.0, 0.3]), T_e_t, ik, _margin)
    assert yaw == 0.0 and q[6] == 0.0
    # only turns up to 50° reachable, flange near its upper limit: the most room is -45°
    ik, _ = _fake_ik(2.7, reach_rad=np.radians(50))
    q, yaw = carry_joints(T_a_t, np.array([0.4, 0.0, 0.3]), T_e_t, ik, _margin)
    assert np.isclose(yaw, -np.pi / 4)
    ik, _ = _fake_ik(0.0, reach_rad=-1.0)
    assert carry_joints(T_a_t, np.array([0.4, 0.0, 0.3]), T_e_t, ik, _margin) is None
