"""Reachability of the seed-003 rig's template viewpoints (docs/g2f.md, "The simulated
system"): for each support and pose, the left camera at the square-on template view of
the box's face toward the arm (upright: 0.22 m out from the front face at the face's
centre height; lying: 0.22 m above the top face), turned about its optical axis by 0, 45,
..., 315°, and the arm's inverse kinematics (its model, from the home pose and 24 spread
seeds, within 5 mm / 1°) asked for the hand pose.

    python scripts/g2f_reach.py [--base-m 0.50] [support=x,y ...]

Prints, per support and pose, the rolls (deg) for which a solution exists.
"""

from __future__ import annotations

import argparse

import numpy as np

from camproj.app.g2f import _labels
from camproj.frames import inv_T, look_at, make_T
from camproj.sim import g2f_rig as R


def view(support: str, pose: str, xy: tuple) -> tuple:
    top = R.SUPPORTS_M[support]
    c = np.array([*xy, 0.0])
    d = c[:2] / np.linalg.norm(c[:2])
    if pose == "upright":
        c[2] = top + R.BOX_SIZE_M[2] / 2
        return c - np.array([*d * (R.BOX_SIZE_M[1] / 2 + 0.22), 0]), c, (0, 0, 1)
    c[2] = top + R.BOX_SIZE_M[1]
    return c + [0, 0, 0.22], c, (d[0], d[1], 0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base-m", type=float, default=R.BASE_HEIGHT_M)
    ap.add_argument("where", nargs="*", help="support=x,y (default: the rig's supports)")
    a = ap.parse_args()
    where = [(k, R.SUPPORT_XY[k]) for k in R.SUPPORTS_M] if not a.where else [
        (w.split("=")[0], tuple(float(v) for v in w.split("=")[1].split(","))) for w in a.where
    ]  # fmt: skip
    _labels()
    scene = R.G2FScene.from_dict({"objects": [{"label": 0}], "base_m": a.base_m})
    with R.G2FRig(scene) as rig:
        arm = rig.arm
        home = np.array([0, -0.3, 0, -2.0, 0, 1.9, 0.8])
        for support, xy in where:
            for pose in ("upright", "lying"):
                eye, c, up = view(support, pose, xy)
                ok = []
                for roll in range(0, 360, 45):
                    Rr = make_T(R.rotation_exp(np.array([0, 0, np.radians(roll)])), [0, 0, 0])
                    T_w_e = look_at(eye, c, up=up) @ Rr @ inv_T(R.stereo_mount())
                    if arm.inverse_kinematics(T_w_e, seeds=[home, *arm.ik_seeds(24)]) is not None:
                        ok.append(roll)
                print(f"base {a.base_m:.2f} m  {support} {xy} {pose}: camera at "
                      f"{np.round(eye, 3).tolist()}, reachable rolls {ok}")  # fmt: skip


if __name__ == "__main__":
    main()
