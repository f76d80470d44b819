"""Scene files shipped with the package: the demo's default scene and the examples."""

from __future__ import annotations

from pathlib import Path

SCENES_DIR = Path(__file__).resolve().parent


def scene_path(name: str) -> Path:
    """Path of a shipped scene by name (``default``, ``two-things``)."""
    p = SCENES_DIR / f"{name}.json"
    if not p.is_file():
        names = sorted(f.stem for f in SCENES_DIR.glob("*.json"))
        raise FileNotFoundError(f"no shipped scene {name!r}; shipped: {names}")
    return p


def default_scene_path() -> Path:
    return scene_path("default")
