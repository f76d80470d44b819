"""What a rig gives the system, and nothing more.

Perception and control code receive only these: colour and depth frames, the bitmap
the system itself chose to project, and joint encoders. A real rig and the simulated
one (``camproj.sim``) implement the same interfaces; simulator ground truth lives behind
``camproj.sim.truth`` and is read by evaluators alone.
"""

from camproj.rig.protocols import (
    Arm,
    ColorCamera,
    Intrinsics,
    Projector,
    RGBDCamera,
    RGBDFrame,
)

__all__ = ["Arm", "ColorCamera", "Intrinsics", "Projector", "RGBDCamera", "RGBDFrame"]
