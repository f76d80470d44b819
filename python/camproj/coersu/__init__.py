"""COERSU (seed 002, Jafari and Jarvis): coarse-calibrated eye-to-hand grasping.

Domain code only: it sees colour images, the arm's positions and the tactile touch
heights, never the simulator (``camproj.sim``) or its truth. ``ga`` is the off-line
genetic tuner of the segmentation (Sec. 3.1, Eq. 1), ``recognition`` the 5-NN scene
analysis (Sec. 3.2, Eqs. 2-5), ``geometry`` the coarse camera model, its image-to-table
mapping (Sec. 3.3, Eq. 6) and the two-height relative alignment (Sec. 3.4, Fig. 8),
``orientation`` the principal-axis yaw (Sec. 3.6, Eq. 7), ``segmentation`` the nine
parameters and their C++ kernel, ``verify`` the touch test (Sec. 3.7) and ``tune``
the tuner's command.
"""
