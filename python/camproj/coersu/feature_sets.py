"""The names of COERSU's feature sets and their one default (seed 002, Sec. 3.2, Eqs. 2-5;
issue 15's extensions). Kept apart from :mod:`camproj.coersu.recognition` (which computes
them) so that the command line can name the choices without importing the kernels.

``"seed"`` is seed 002's seven (perimeter, area, A of Eq. 2, B of Eq. 3, mean red, green,
blue); ``"extended"`` appends our solidity and Hu's phi3; ``"width"`` also the head's width
ratio. :data:`DEFAULT_FEATURE_SET` is the default of ``camproj coersu train|classify|pick``
and of the studies (``--coersu-features``): the set the recognition study measured best on
held-out views (docs/coersu.md).
"""

from __future__ import annotations

FEATURES = ("perimeter_px", "area_px", "A", "B", "mean_r", "mean_g", "mean_b")
FEATURES_EXTENDED = FEATURES + ("solidity", "phi3")  # ours, beyond seed 002 (issue 15)
FEATURES_WIDTH = FEATURES_EXTENDED + ("head_width_ratio",)  # ours, issue 15's fifth pass
FEATURE_SETS = {"seed": FEATURES, "extended": FEATURES_EXTENDED, "width": FEATURES_WIDTH}
DEFAULT_FEATURE_SET = "width"
