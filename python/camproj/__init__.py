"""camproj: RGB-D camera-projector feedback and SIPVS grasping.

Implements the system of Robot-to-human feedback and automatic object grasping using an
RGB-D camera-projector system (the seed, ``shared/seeds/000_5f5e1c019110e6f8.txt``) on a
simulated PyBullet rig. See ``docs/frames.md`` for the frame notation.
"""

__version__ = "0.1.0"
