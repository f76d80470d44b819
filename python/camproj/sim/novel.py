"""Novel objects: pybullet_data's ``random_urdfs``, objects the project was never tuned on.

The library (:mod:`camproj.sim.library`) is what the detector's parameters were chosen
on. This set tests whether they generalise. ``random_urdfs/NNN/NNN.urdf`` (NNN = 000 to
999) are random blobs: one concave mesh each, modelled at 0.015 scale, 0.1-0.2 m across.

**The split** (docs/parameters.md): parameters may be tuned on numbers 700-999
(:data:`TUNE`), figures are reported on 600-699 (:data:`TEST`), and numbers below 600 are
kept for checks from outside the project: :func:`novel_spec` and :func:`novel_numbers`
refuse them (an assertion) unless called with ``reserved=True``, which nothing in the
package does.

**The filter**, at :data:`SCALE` (0.6 of the URDF's own size), over the collision
geometry's AABB at the identity pose (PyBullet's ``getAABB``, margin included):

- the short horizontal side in [0.02, 0.07] m: the gripper opens 0.08 m, and under
  0.02 m the object is a sliver on the table;
- the long horizontal side at most 0.14 m and the height in [0.02, 0.15] m (the
  library's bounds);
- **stable**: dropped 2 mm onto a plane at the identity pose and simulated 2 s (PyBullet's
  default 240 Hz step, gravity 9.81), it tilts by under 5 degrees and drifts under
  0.01 m. A blob that topples would settle in a pose whose footprint the truth (which
  follows the yaw only) does not know.

The survey takes about 30 s per 300 numbers, so its result is kept in
``camproj/sim/data/novel_objects.json`` (``python -m camproj.sim.novel`` rewrites it;
``tests/test_novel.py`` re-runs it on a few numbers and compares).

**Colours.** The URDFs give each blob an arbitrary saturated rgba (lime, cyan, ...) and
no texture. Each novel object instead gets a colour drawn, seeded by its number, from
:data:`PALETTE`, colours of everyday things (wood, cardboard, white and black plastic,
the library's primaries, ...), with a ±8 % brightness jitter from the same seed.
"""

from __future__ import annotations

import functools
import json
import os
from pathlib import Path

import numpy as np

SCALE = 0.6
TUNE = range(700, 1000)
TEST = range(600, 700)
RESERVED_BELOW = 600
SHORT_SIDE_M = (0.02, 0.07)
LONG_SIDE_MAX_M = 0.14
HEIGHT_M = (0.02, 0.15)
MAX_TILT_DEG = 5.0
MAX_DRIFT_M = 0.01
SETTLE_STEPS = 480

DATA = Path(__file__).with_name("data") / "novel_objects.json"

# everyday colours (rgb): wood, cardboard, white, black and grey plastic, terracotta,
# the library's red, blue, green, yellow, orange and purple, pastel pink and sky blue
PALETTE = (
    (0.55, 0.38, 0.22),
    (0.70, 0.55, 0.38),
    (0.92, 0.92, 0.90),
    (0.10, 0.10, 0.11),
    (0.45, 0.46, 0.48),
    (0.72, 0.36, 0.22),
    (0.80, 0.08, 0.10),
    (0.15, 0.30, 0.75),
    (0.20, 0.55, 0.25),
    (0.92, 0.78, 0.12),
    (0.98, 0.50, 0.05),
    (0.50, 0.22, 0.65),
    (0.95, 0.62, 0.72),
    (0.50, 0.72, 0.90),
)


def _check(number: int, reserved: bool) -> None:
    assert reserved or number >= RESERVED_BELOW, (
        f"random_urdfs/{number:03d} is reserved for checks from outside (numbers below "
        f"{RESERVED_BELOW}); pass reserved=True only for such a check"
    )


def novel_urdf(number: int, reserved: bool = False) -> str:
    """The URDF of ``random_urdfs/NNN`` relative to pybullet_data."""
    _check(number, reserved)
    return f"random_urdfs/{number:03d}/{number:03d}.urdf"


def novel_name(number: int) -> str:
    return f"novel_{number:03d}"


def novel_colour(number: int) -> list[float]:
    """The seeded plausible colour (rgba) of novel object ``number`` (module docstring)."""
    rng = np.random.default_rng(number)
    base = np.asarray(PALETTE[int(rng.integers(len(PALETTE)))])
    rgb = np.clip(base * rng.uniform(0.92, 1.08), 0.0, 1.0)
    return [round(float(v), 3) for v in rgb] + [1.0]


def survey(numbers: range | list[int], reserved: bool = False) -> dict[str, dict]:
    """The filter of the module docstring run over ``numbers``: per number its AABB
    extents (m), settled tilt (deg), drift (m) and whether it is kept."""
    import pybullet as pb

    from camproj.sim.shapes import pybullet_data_path, resolve_urdf

    out: dict[str, dict] = {}
    cid = pb.connect(pb.DIRECT)
    try:
        pb.setAdditionalSearchPath(pybullet_data_path(), physicsClientId=cid)
        pb.setGravity(0, 0, -9.81, physicsClientId=cid)
        pb.loadURDF("plane.urdf", physicsClientId=cid)
        for n in numbers:
            path = resolve_urdf(novel_urdf(n, reserved))
            if not os.path.exists(path):
                continue
            b = pb.loadURDF(path, useFixedBase=True, globalScaling=SCALE, physicsClientId=cid)
            lo, hi = (np.asarray(v) for v in pb.getAABB(b, physicsClientId=cid))
            pb.removeBody(b, physicsClientId=cid)
            d = hi - lo
            short, long_ = float(min(d[:2])), float(max(d[:2]))
            fits = (
                SHORT_SIDE_M[0] <= short <= SHORT_SIDE_M[1]
                and long_ <= LONG_SIDE_MAX_M
                and HEIGHT_M[0] <= d[2] <= HEIGHT_M[1]
            )
            row = {"extent_m": [round(float(v), 4) for v in d], "fits": bool(fits)}
            if fits:
                b = pb.loadURDF(
                    path, basePosition=[0, 0, -lo[2] + 0.002], globalScaling=SCALE,
                    physicsClientId=cid,
                )  # fmt: skip
                p0 = np.asarray(pb.getBasePositionAndOrientation(b, physicsClientId=cid)[0])
                for _ in range(SETTLE_STEPS):
                    pb.stepSimulation(physicsClientId=cid)
                pos, orn = pb.getBasePositionAndOrientation(b, physicsClientId=cid)
                pb.removeBody(b, physicsClientId=cid)
                R = np.asarray(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
                tilt = float(np.degrees(np.arccos(np.clip(R[2, 2], -1.0, 1.0))))
                drift = float(np.hypot(*(np.asarray(pos) - p0)[:2]))
                row.update(tilt_deg=round(tilt, 2), drift_m=round(drift, 4))
                row["kept"] = tilt < MAX_TILT_DEG and drift < MAX_DRIFT_M
            else:
                row["kept"] = False
            out[str(n)] = row
    finally:
        pb.disconnect(cid)
    return out


@functools.cache
def _table() -> dict[str, dict]:
    return json.loads(DATA.read_text())["objects"]


def novel_numbers(split: str) -> list[int]:
    """The kept numbers of a split: ``"tune"`` (700-999) or ``"test"`` (600-699)."""
    rng = {"tune": TUNE, "test": TEST}.get(split)
    if rng is None:
        raise ValueError(f"unknown novel split {split!r} (tune or test)")
    for n in rng:
        _check(n, False)
    table = _table()
    return [n for n in rng if table.get(str(n), {}).get("kept")]


def novel_spec(name: str, reserved: bool = False) -> dict:
    """The scene-file object dict (no xy, no yaw) of ``novel_NNN``."""
    number = int(name.removeprefix("novel_"))
    _check(number, reserved)
    return {"urdf": novel_urdf(number, reserved), "scale": SCALE, "rgba": novel_colour(number)}


def is_novel_name(name: str) -> bool:
    return name.startswith("novel_") and name.removeprefix("novel_").isdigit()


def main() -> None:
    """Rewrite the survey table (tuning and test numbers only)."""
    objects = {**survey(TEST), **survey(TUNE)}
    DATA.parent.mkdir(exist_ok=True)
    DATA.write_text(
        json.dumps(
            {
                "scale": SCALE,
                "filter": "see camproj.sim.novel's docstring",
                "objects": dict(sorted(objects.items(), key=lambda kv: int(kv[0]))),
            },
            indent=0,
        )
        + "\n"
    )
    kept = sum(r["kept"] for r in objects.values())
    print(f"wrote {DATA}: {kept} of {len(objects)} kept")


if __name__ == "__main__":
    main()
