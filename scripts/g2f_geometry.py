"""Measure the geometric g2f goals of issue #16 on synthetic data (seconds to run):

    python scripts/g2f_geometry.py

Eq. 3 depth at 0.4-1.2 m (6 cm baseline, f = 400 px, 0.3 px noise); the rejection of
random left-right re-pairings by the depth-ratio filter (alone, and with the Eq. 3
residual); the normal voting over noisy planar patches of each prototype.
"""

from __future__ import annotations

import numpy as np

from camproj.g2f import gross, normals, stereo
from camproj.g2f import synthetic as sy


def main() -> None:
    rng = np.random.default_rng(0)
    K, R_s, T_s = sy.stereo_rig()
    rel, rej_seed, rej, keep_good = [], [], [], []
    for _ in range(20):
        n = 300
        z = rng.uniform(0.4, 1.2, n)
        uv = np.column_stack([rng.uniform(10, 310, n), rng.uniform(10, 230, n)])
        X_L = stereo.normalised(K, uv) * z[:, None]
        uv_R = sy.project(K, X_L @ R_s.T + T_s) + rng.normal(0, 0.3, (n, 2))
        uv = uv + rng.normal(0, 0.3, (n, 2))
        z_L, _, ratio, res = stereo.stereo_depth(
            stereo.normalised(K, uv), stereo.normalised(K, uv_R), R_s, T_s
        )
        rel.append(np.abs(z_L - z) / z)
        uv_R2, inj = sy.inject_mismatches(uv_R, 100, rng)
        _, _, ratio, res = stereo.stereo_depth(
            stereo.normalised(K, uv), stereo.normalised(K, uv_R2), R_s, T_s
        )
        a = stereo.depth_ratio_inliers(ratio)
        b = stereo.depth_ratio_inliers(ratio, residual=res * K[0, 0])
        rej_seed.append((~a[inj]).mean())
        rej.append((~b[inj]).mean())
        keep_good.append(b[~inj].mean())
    print(
        "Eq. 3 depth, 0.4-1.2 m: median relative error "
        f"{100 * np.median(np.concatenate(rel)):.2f} %"
    )
    print(
        f"injected mismatches rejected: ratio alone {100 * np.mean(rej_seed):.1f} %, "
        f"with the Eq. 3 residual {100 * np.mean(rej):.1f} % "
        f"(correct matches kept {100 * np.mean(keep_good):.1f} %)"
    )
    R_w_c = gross.look_along(np.array([1.0, 0.2, -0.5]), np.array([0.0, -1.0, 0.0]))
    protos = normals.prototype_normals(R_w_c)
    right = np.zeros(4)
    trials = 200
    for truth in range(4):
        for _ in range(trials):
            nn = protos[truth] + rng.normal(0, 0.08, 3)
            nn /= np.linalg.norm(nn)
            u = np.cross(nn, [0.3, 0.5, 0.8])
            u /= np.linalg.norm(u)
            v = np.cross(nn, u)
            ab = rng.uniform(-0.04, 0.04, (120, 2))
            P = np.array([0.6, 0.1, 0.8]) + ab @ np.vstack([u, v])
            P += rng.normal(0, 0.002, (120, 1)) * nn
            P[:15] += rng.normal(0, 0.05, (15, 3))
            right[truth] += normals.vote_normal(P, protos)["index"] == truth
    print(
        "normal voting, correct prototype per prototype (surface ~5 deg off, 2 mm noise, "
        f"12 % outliers): {', '.join(f'{100 * r / trials:.1f} %' for r in right)}"
    )


if __name__ == "__main__":
    main()
