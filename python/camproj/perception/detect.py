"""Salient-object detection with depth and object frames (seed Sec. 3.3 and 3.4).

One call per RGB-D frame, camera frame only, from the calibration alone:

1. disparity pre-processing (Fig. 3 b-d): the table removed (Mᵢᵀπ ≤ margin), then the
   background (the disparity histogram's peak when it lies beyond the workspace, and
   anything outside the workspace volume: the seed's range alternative);
2. the saliency map: Itti's intensity, colour-opponency and orientation features plus
   the pre-processed disparity, weighted by W = −log p(M) (Sec. 2.2, Fig. 3 e);
3. the thresholded saliency (Fig. 3 f), intersected with the pre-processed disparity and
   cut into 8-connected regions; regions below an area threshold are dropped;
4. per region, its points, Mahalanobis outlier removal, PCA axes, the reference point p_π
   and the facing direction w (Eq. 2).

Every hot step is a C++ kernel of ``camproj._core``; this module only orchestrates.
Detection runs on a frame captured with the projector blanked, so the system never
takes its own patterns for objects.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from camproj import _core
from camproj.calib.calibration import Calibration
from camproj.perception.colour_split import ColourSplitParams, colour_split
from camproj.perception.footprint import footprint_rectangle, side_direction, surface_normals
from camproj.perception.occlusion import OcclusionParams, complete_occluded
from camproj.perception.separate import SeparationParams, separate_regions
from camproj.reference.separate import table_basis
from camproj.rig.protocols import RGBDFrame

FEATURES = ("intensity", "colour", "orientation", "disparity")  # the conspicuity maps' order
WEIGHTINGS = ("information", "equal")


@dataclass(frozen=True)
class Variant:
    """Which cues the detector uses: the full seed detector and its ablations (issue #20).

    ``features``: the conspicuity maps summed into the saliency map S (a subset of
    :data:`FEATURES`); ``weighting``: ``"information"``, the seed's W(M) = −ln p(M) (Sec.
    2.2), or ``"equal"``, W = 1 for every map kept; ``saliency_gate``: the thresholded
    saliency gates the regions (Sec. 3.3, Fig. 3 f; False: the disparity segmentation
    alone, "depth only"); ``disparity_segmentation``: regions are cut in the pre-processed
    disparity and split by the separation step (False: "saliency only", the 8-connected
    regions of the thresholded map over every pixel with a depth, no table removal, no
    separation). The saliency kernel returns its conspicuity maps and weights, so a
    variant recombines them (:func:`weighted_saliency`, the kernel's own Step 6 sum); the
    full variant keeps the kernel's map itself.
    """

    name: str = "full"
    features: tuple[str, ...] = FEATURES
    weighting: str = "information"
    saliency_gate: bool = True
    disparity_segmentation: bool = True

    def __post_init__(self) -> None:
        bad = [f for f in self.features if f not in FEATURES]
        if bad or not self.features:
            raise ValueError(f"features: expected a non-empty subset of {FEATURES}, got {bad}")
        if self.weighting not in WEIGHTINGS:
            raise ValueError(f"weighting: expected one of {WEIGHTINGS}, got {self.weighting!r}")
        if not (self.saliency_gate or self.disparity_segmentation):
            raise ValueError("saliency_gate, disparity_segmentation: one must be on")

    @property
    def is_full(self) -> bool:
        return (
            set(self.features) == set(FEATURES)
            and self.weighting == "information"
            and self.saliency_gate
            and self.disparity_segmentation
        )


FULL = Variant()
VARIANTS: dict[str, Variant] = {
    v.name: v
    for v in (
        FULL,
        *(Variant(f"no_{f}", features=tuple(g for g in FEATURES if g != f)) for f in FEATURES),
        Variant("equal_weights", weighting="equal"),
        Variant("depth_only", saliency_gate=False),
        Variant("saliency_only", disparity_segmentation=False),
    )
}


def weighted_saliency(
    conspicuity: np.ndarray, weights: np.ndarray, variant: Variant = FULL
) -> tuple[np.ndarray, np.ndarray]:
    """The saliency map of a variant from the kernel's conspicuity maps (seed Sec. 2.2).

    Parameters
    ----------
    conspicuity : (4, h, w) float32
        The conspicuity maps of intensity, colour, orientation and disparity, in [0, 1].
    weights : (4,) float32
        Their information weights W(M) = −ln p(M) (seed Sec. 2.2, Eq. for W).
    variant : Variant
        The maps kept and the weighting (equal: W = 1 for each map kept).

    Returns
    -------
    saliency : (h, w) float32
        S = ((W0 M0 + W1 M1) + W2 M2) + W3 M3 over the kept maps (the others with W = 0),
        divided by its maximum when that is > 0: the kernel's Step 6 in its order.
    used_weights : (4,) float32
        The weights the sum used.

    References
    ----------
    Seed 000, Sec. 2.2 (information-theoretic feature weighting), Sec. 3.3 (disparity as a
    fourth feature); ``cpp/include/camproj/saliency.hpp`` Step 6.
    """
    cons = np.asarray(conspicuity, np.float32)
    base = np.ones(4, np.float32) if variant.weighting == "equal" else np.asarray(weights)
    w = np.array(
        [base[i] if f in variant.features else 0.0 for i, f in enumerate(FEATURES)], np.float32
    )
    sal = w[0] * cons[0]
    for i in range(1, 4):
        sal = sal + w[i] * cons[i]
    smax = np.float32(sal.max())
    if smax > 0:
        sal = sal / smax
    return sal.astype(np.float32), w


@dataclass(frozen=True)
class DetectionParams:
    """Tunable thresholds of the detector (units in the names)."""

    table_margin_m: float = 0.007  # points this close to the table plane are table
    max_height_m: float = 0.35  # above this height over the table: not an object
    # the workspace volume in the calibration's table frame (the range threshold of 3.3)
    workspace_x_m: tuple[float, float] = (-0.30, 0.30)
    workspace_y_m: tuple[float, float] = (-0.22, 0.22)
    saliency_threshold: float = 0.25  # on the [0, 1] saliency map (#20's tuning: parameters.md)
    weight_tau: float = 0.5  # the threshold τ of p(M), a fraction of each map's maximum
    min_area_px: int = 150  # regions smaller than this (full-resolution pixels) are dropped
    # Beyond the seed (issue #20): how the thresholded saliency gates the disparity regions.
    # "pixels": the seed's intersection (Fig. 3 f with the disparity, pixel by pixel);
    # "regions": each region of the pre-processed disparity is kept whole when at least
    # region_salient_fraction of its pixels are above the threshold, dropped otherwise.
    # Measured (docs/perception.md, "What each cue earns"): "regions" detects as depth only
    # does, and numbers the cable as depth only does.
    # "grow" (the default, issues #14/#20): the regions of "pixels" select which whole
    # regions of the pre-processed disparity are objects (grown_regions), so the saliency
    # decides what is an object and the depth where it ends (low contrast: docs).
    saliency_gate: str = "grow"
    region_salient_fraction: float = 0.25
    # Beyond the seed: objects whose footprint on the table (the convex hull of their points
    # dropped onto π) is smaller than this are dropped, a size that does not shrink with
    # distance as a pixel count does (a 242-pixel fragment beside a real mug; issue #14).
    # The smallest library and novel footprints are 6 cm² (an upright glue stick) and 4 cm².
    min_footprint_cm2: float = 3.0
    # Beyond the seed (issue #14): regions from min_region_px up to min_area_px are kept as
    # small objects (a 2.4 cm novel blob seen at 0.9 m) when their footprint is at least
    # min_footprint_cm2 and their pixels fill at least min_small_fill of it (pixels times
    # the pixel's size on the table, (z/f)², over the footprint's area): a noise strand
    # left of a flat object (a phone's top 3 mm above the table margin) is sparse, an
    # object is not; and when no larger object's footprint comes within min_small_gap_m of
    # theirs (else they are a piece of it, dropped as before). Regions under min_region_px
    # are dropped.
    min_region_px: int = 60
    min_small_fill: float = 0.25
    min_small_gap_m: float = 0.015
    # and a small region must stand at least this high above the table (its points' height):
    # a flat cable's 7 mm, just above the table margin in noise, is no object
    min_small_height_m: float = 0.015
    # Beyond the seed (issues #14, #20), every region: it must stand clear of the table
    # margin by the depth noise, its points' median height above the table exceeding
    # table_margin_m by at least min_clearance_sigmas times the sensor's axial noise
    # sigma(z) = a + b (z - 0.4)^2 at its depth (Nguyen, Izadi and Lovell, 3DIMPVT 2012, for
    # the Kinect v1: a = 1.2 mm, b = 1.9 mm/m^2). A surface at or below the margin (a 7 mm
    # cable under the 7 mm margin) is seen only through the noise's upper tail, whose
    # median lies 0.67 sigma above the margin (a half-normal's); a 10 mm phone 1.5-1.7
    # sigma. 0: off.
    min_clearance_sigmas: float = 1.0
    depth_sigma_a_m: float = 0.0012
    depth_sigma_b_per_m: float = 0.0019
    mahalanobis_T: float = 2.5  # the outlier threshold T of Sec. 3.4
    min_points: int = 30
    # Beyond the seed: take p_π and w from the minimum-area rectangle of the region's
    # points dropped onto the table (its centre, and its side normals chosen by Eq. 2's
    # rule) instead of from the PCA of the visible surface, which tilts on tall or
    # obliquely seen boxes (the seed's Fig. 15 b failure). False: the seed's method.
    footprint_facing: bool = True
    # Beyond the seed: a near-square footprint rectangle (sides within SQUARE_FOOTPRINT)
    # faces the camera's direction only where the seen footprint is round — its hull's
    # narrowest width at least this fraction of its widest, as the strict criterion's
    # round objects (eval/detection.py); a square box or blob has sides, a can has none
    # (which of the two: box_fill_ratio).
    round_footprint_ratio: float = 0.9
    # Beyond the seed (issue #14): a near-square, not round footprint is a box when its hull
    # covers at least this fraction of its rectangle (a box ~1, a disc 0.79): its w is the
    # rectangle's side nearest the camera; a blob below it keeps the seed's w (PCA axes).
    box_fill_ratio: float = 0.9
    # Beyond the seed (issue #14): the footprint rectangle turned to the object's seen side
    # faces (footprint.side_direction) where they agree on one direction: normals from
    # central differences side_step_px apart, side pixels |n·N_π| <= side_max_up, at least
    # side_min_pixels of them, mean resultant of 4θ >= side_min_resultant. The rectangle's
    # side nearest the camera is then w, near-square or not (round footprints still face
    # the camera). False: the rules above alone.
    side_faces: bool = True
    side_step_px: int = 3
    side_max_up: float = 0.5
    side_min_pixels: int = 60
    side_min_resultant: float = 0.6
    # Beyond the seed: each region split into the objects it holds by its points'
    # clusters on the table plane (perception/separate.py); None: the seed's regions.
    separation: SeparationParams | None = field(default_factory=SeparationParams)
    # Beyond the seed (issue #14): the p_π of an object cut by a nearer one is the centre of
    # its footprint extended into what the nearer one hides (perception/occlusion.py);
    # None: the seen footprint's centre.
    occlusion: OcclusionParams | None = field(default_factory=OcclusionParams)
    # the cues used (issue #20's ablations); the default is the seed's full detector
    variant: Variant = FULL
    # Beyond the seed (issues #14, #20): each region cut where its colour opponency (the
    # seed's colour feature) says two objects touch (perception/colour_split.py); only for
    # variants that use the saliency gate and its colour map. None: no colour split.
    colour_split: ColourSplitParams | None = field(default_factory=ColourSplitParams)


@dataclass
class DetectedObject:
    """One detected object, camera (``w``) frame, metres."""

    number: int
    p_pi_w: np.ndarray  # reference point on the table (Sec. 3.4)
    w_w: np.ndarray  # facing direction (Eq. 2), unit, in the table plane
    w_prime_w: np.ndarray  # N_π × w
    axes_w: np.ndarray  # (3, 3) columns x1, x2, x3 of the object frame
    mean_w: np.ndarray  # origin of the object frame (mean of the inliers)
    extent_m: np.ndarray  # along x1, x2, and height above the table
    eigenvalues_m2: np.ndarray
    pixels: int
    bbox_px: tuple[int, int, int, int]  # u0, v0, u1, v1 (inclusive)
    label: int  # its label in the region image
    # the region touches the image border: the object is cut by the frame and its extent,
    # p_π and w come from the part in view only
    truncated: bool = False
    # the region's points dropped onto the table plane, their convex hull (K, 3), camera
    # frame: the object's footprint as the depth map sees it
    footprint_w: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    footprint_area_m2: float = 0.0  # the area of footprint_w
    median_height_m: float = 0.0  # the median height of its region's points above the table

    @property
    def T_w_o(self) -> np.ndarray:
        """The object frame's pose ``ʷH_o`` (seed Sec. 4.2)."""
        T = np.eye(4)
        T[:3, :3] = self.axes_w
        T[:3, 3] = self.mean_w
        return T


@dataclass
class Detection:
    objects: list[DetectedObject]
    disparity_raw: np.ndarray
    disparity_table_removed: np.ndarray
    disparity_background_removed: np.ndarray
    saliency: np.ndarray  # (H/4, W/4) in [0, 1]
    saliency_thresholded: np.ndarray  # bool, same size
    labels: np.ndarray  # (H, W) int32 regions, 0 = none
    weights: np.ndarray  # W(M) of intensity, colour, orientation, disparity
    timing_ms: dict = field(default_factory=dict)


@dataclass(frozen=True)
class TablePlane:
    """The geometry detection needs besides the frame: the camera matrix ``K``, the
    support plane ``plane_w = [n, d]`` (unit ``n`` up, ``n·X + d`` = height, m) and a
    table frame ``T_w_table`` (z = n, origin on the plane) in which the workspace ranges
    of :class:`DetectionParams` are taken. From a calibration
    (:meth:`from_calibration`), or from depth alone (camproj.perception.support)."""

    K: np.ndarray
    plane_w: np.ndarray
    T_w_table: np.ndarray

    @staticmethod
    def from_calibration(cal: Calibration) -> TablePlane:
        return TablePlane(cal.kinect.K, cal.plane_w, cal.T_w_table)


def reference_kernels() -> object:
    """The numpy twins of the detection kernels, in the shape of ``camproj._core``."""
    from types import SimpleNamespace

    from camproj.reference import cloud, saliency, separate

    return SimpleNamespace(
        preprocess_disparity=cloud.preprocess_disparity,
        saliency=saliency.saliency,
        segment_regions=cloud.segment_regions,
        separate_regions=separate.separate_regions,
        region_points=cloud.region_points,
        object_frames=cloud.object_frames,
    )


def detect(
    frame: RGBDFrame,
    cal: Calibration | TablePlane,
    params: DetectionParams | None = None,
    kernels: object = _core,
) -> Detection:
    """Detect the salient objects of one RGB-D frame (seed Sec. 3.3, 3.4).

    ``cal``: the system calibration, or a :class:`TablePlane` (the plane found in the
    depth when there is no projector calibration). ``kernels``: the C++ core (default) or
    :func:`reference_kernels` (the numpy twins).
    """
    p = params or DetectionParams()
    _core = kernels  # noqa: N806 - the kernels of this call
    table = cal if isinstance(cal, TablePlane) else TablePlane.from_calibration(cal)
    K = np.ascontiguousarray(table.K, dtype=np.float64)
    depth = np.ascontiguousarray(frame.depth_m, dtype=np.float32)
    rgb = np.ascontiguousarray(frame.rgb, dtype=np.uint8)
    plane = np.ascontiguousarray(table.plane_w, dtype=np.float64)
    t0 = time.perf_counter()
    raw, table_removed, objects_disp = _core.preprocess_disparity(
        depth, K, plane, np.ascontiguousarray(table.T_w_table, dtype=np.float64),
        table_margin_m=p.table_margin_m, max_height_m=p.max_height_m,
        workspace_x_m=p.workspace_x_m, workspace_y_m=p.workspace_y_m,
    )  # fmt: skip
    t1 = time.perf_counter()
    saliency, conspicuity, weights = _core.saliency(rgb, objects_disp, weight_tau=p.weight_tau)
    v = p.variant
    if not v.is_full:
        saliency, weights = weighted_saliency(conspicuity, weights, v)
    t2 = time.perf_counter()
    thresholded = saliency > p.saliency_threshold
    by_region = v.saliency_gate and v.disparity_segmentation and p.saliency_gate == "regions"
    gate = thresholded if v.saliency_gate and not by_region else np.ones_like(thresholded)
    # saliency only: the thresholded map's regions over every pixel with a depth
    seg_disp = objects_disp if v.disparity_segmentation else (raw > 0).astype(np.float32)
    small = min(p.min_region_px, p.min_area_px)
    labels, n = _core.segment_regions(gate.astype(np.uint8), seg_disp, min_area_px=small)
    if by_region:
        labels, n = salient_regions(labels, n, thresholded, p.region_salient_fraction)
    elif v.saliency_gate and v.disparity_segmentation and p.saliency_gate == "grow":
        labels, n = grown_regions(labels, n, thresholded, seg_disp, small, _core)
    t3a = time.perf_counter()
    if v.disparity_segmentation:
        labels, n = separate_regions(
            labels, n, depth, K, plane, p.separation, small, _core
        )  # fmt: skip
    if p.colour_split is not None and v.saliency_gate and "colour" in v.features:
        if v.disparity_segmentation:
            labels, n = colour_split(labels, n, rgb, p.min_area_px, p.colour_split)
    t3 = time.perf_counter()
    points, offsets = _core.region_points(depth, K, labels, n)
    frames = _core.object_frames(
        points, offsets, plane, mahalanobis_T=p.mahalanobis_T, min_points=p.min_points
    )
    t4 = time.perf_counter()
    objects = _objects(frames, labels, n, K)
    _add_footprints(objects, points, offsets, plane)
    objects = _drop_small(objects, p, K[0, 0] * K[1, 1], plane)
    if p.footprint_facing:
        normals = None
        if p.side_faces and objects:
            normals = surface_normals(_points_map(depth, K), labels, p.side_step_px)
        for o in objects:
            faces = None if normals is None else normals[labels == o.label]
            _facing_from_footprint(o, plane, p.round_footprint_ratio, p.box_fill_ratio, faces, p)
        if p.occlusion is not None:
            complete_occluded(objects, labels, depth, K, plane, p.occlusion)
    t5 = time.perf_counter()
    timing = {
        "preprocess": 1e3 * (t1 - t0),
        "saliency": 1e3 * (t2 - t1),
        "segmentation": 1e3 * (t1 - t0 + t3a - t2),
        "separation": 1e3 * (t3 - t3a),
        "frames": 1e3 * (t4 - t3),
        "total": 1e3 * (t5 - t0),
    }
    return Detection(
        objects=objects,
        disparity_raw=raw,
        disparity_table_removed=table_removed,
        disparity_background_removed=objects_disp,
        saliency=saliency,
        saliency_thresholded=thresholded,
        labels=labels,
        weights=weights,
        timing_ms={k: round(v, 3) for k, v in timing.items()},
    )


def salient_regions(
    labels: np.ndarray, n: int, thresholded: np.ndarray, min_fraction: float
) -> tuple[np.ndarray, int]:
    """The disparity regions whose pixels are salient enough, kept whole (issue #20).

    Parameters
    ----------
    labels : (H, W) int32
        Regions 1..n of the pre-processed disparity (seed Fig. 3 d), 0 = none.
    n : int
        The number of regions.
    thresholded : (H/k, W/k) bool
        The thresholded saliency map (seed Fig. 3 f), k the integer scale factor.
    min_fraction : float
        A region is kept when at least this fraction of its pixels lie above threshold.

    Returns
    -------
    labels, n
        The kept regions relabelled 1..m in their order.

    References
    ----------
    Seed 000, Sec. 3.3: "the object locations are estimated by the conspicuous regions in
    the thresholded saliency map"; here the conspicuity decides which depth regions are
    objects, and the depth alone where each one ends.
    """
    if n == 0:
        return labels, 0
    k = labels.shape[0] // thresholded.shape[0]
    up = np.repeat(np.repeat(thresholded, k, axis=0), k, axis=1)
    flat = labels.ravel()
    area = np.bincount(flat, minlength=n + 1)
    hot = np.bincount(flat, weights=up.ravel(), minlength=n + 1)
    keep = hot[1:] >= min_fraction * np.maximum(area[1:], 1)
    lut = np.zeros(n + 1, np.int32)
    lut[1:][keep] = np.arange(1, int(keep.sum()) + 1, dtype=np.int32)
    return lut[labels], int(keep.sum())


def grown_regions(
    gated: np.ndarray,
    n: int,
    thresholded: np.ndarray,
    disparity: np.ndarray,
    min_area_px: int,
    kernels: object = _core,
) -> tuple[np.ndarray, int]:
    """The whole disparity regions that hold a salient region (issues #14, #20).

    Parameters
    ----------
    gated : (H, W) int32
        The regions of the thresholded saliency intersected with the pre-processed
        disparity (seed Fig. 3 f), at least ``min_area_px`` each; 0 = none.
    n : int
        Their number.
    thresholded : (H/k, W/k) bool
        The thresholded saliency map (its shape: the mask the kernel upsamples).
    disparity : (H, W) float32
        The pre-processed disparity (seed Fig. 3 d).
    min_area_px : int
        The region area threshold.
    kernels : module
        ``camproj._core`` or :func:`reference_kernels` (its ``segment_regions``).

    Returns
    -------
    labels, n
        The 8-connected regions of the pre-processed disparity (at least ``min_area_px``)
        that contain a pixel of a gated region, relabelled 1..m in their order.

    References
    ----------
    Seed 000, Sec. 3.3: the conspicuous regions of the thresholded saliency map locate the
    objects (which regions are objects: the gate); the disparity segmentation, Fig. 3 d,
    here also says where each one ends, so a dim or low-contrast object's footprint is
    whole where its saliency is not. A region the gate leaves under the area threshold (a
    flat cable cut to pieces) holds no gated pixel and stays out, as in the seed.
    """
    if n == 0:
        return gated, 0
    ones = np.ones(thresholded.shape, np.uint8)
    full, nf = kernels.segment_regions(ones, disparity, min_area_px=min_area_px)
    if nf == 0:
        return full, 0
    hit = np.bincount(full[gated > 0], minlength=nf + 1) > 0
    hit[0] = False
    lut = np.zeros(nf + 1, np.int32)
    lut[hit] = np.arange(1, int(hit.sum()) + 1, dtype=np.int32)
    return lut[full], int(hit.sum())


def _add_footprints(
    objects: list[DetectedObject], points: np.ndarray, offsets: np.ndarray, plane: np.ndarray
) -> None:
    """Each object's footprint, the convex hull of its region's points on the table plane,
    and its points' median height above the plane."""
    import cv2

    n = plane[:3]
    e1, e2 = table_basis(plane)
    for o in objects:
        P = points[offsets[o.label - 1] : offsets[o.label]].astype(np.float64)
        if len(P) < 3:
            continue
        h = P @ n + plane[3]
        o.median_height_m = float(np.median(np.abs(h)))
        on_plane = P - np.outer(h, n)
        uv = np.column_stack([on_plane @ e1, on_plane @ e2]).astype(np.float32)
        hull = cv2.convexHull(_hull_candidates(uv)).reshape(-1, 2).astype(np.float64)
        o.footprint_area_m2 = float(cv2.contourArea(hull.astype(np.float32)))
        o.footprint_w = np.outer(hull[:, 0], e1) + np.outer(hull[:, 1], e2) - plane[3] * n


def _hull_candidates(uv: np.ndarray) -> np.ndarray:
    """The points of ``uv`` (K, 2) that may be convex-hull vertices: those not strictly
    inside the quadrilateral of its extreme points (least and greatest u, v, u + v and
    u - v: Akl and Toussaint, "A fast convex hull algorithm", Inf. Process. Lett. 1978).
    A point strictly inside a polygon of hull points is no hull vertex, so the hull of the
    rest is the hull of all; cv2.convexHull sorts its input, so its output is the same."""
    if len(uv) < 64:
        return uv
    p = uv.astype(np.float64)
    keys = (p[:, 0], p[:, 0] + p[:, 1], p[:, 1], p[:, 1] - p[:, 0])
    # the extremes in the directions (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0), (1, 1),
    # (0, 1), (-1, 1): a convex polygon, counter-clockwise (u right, v up)
    idx = [int(np.argmin(k)) for k in keys] + [int(np.argmax(k)) for k in keys]
    poly = p[idx]
    inside = np.ones(len(p), bool)
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        if np.array_equal(a, b):
            continue
        inside &= (b[0] - a[0]) * (p[:, 1] - a[1]) - (b[1] - a[1]) * (p[:, 0] - a[0]) > 1e-12
    return uv if inside.all() else uv[~inside]


def _drop_small(
    objects: list[DetectedObject], p: DetectionParams, f2: float, plane: np.ndarray
) -> list[DetectedObject]:
    """The objects kept, renumbered 1..m in their order: a footprint of at least
    ``p.min_footprint_cm2`` (those without one, fewer than 3 points, go too) and, for a
    region under ``p.min_area_px`` pixels, pixels filling at least ``p.min_small_fill`` of
    it — pixels · z² / (f_x f_y) (each pixel's size at the object's depth z, ``f2`` = f_x
    f_y) over the footprint's area — a height above the table of at least
    ``p.min_small_height_m`` and no larger object's footprint within
    ``p.min_small_gap_m``. Beyond the seed, whose area threshold is in pixels (Sec. 3.3,
    Fig. 3 f): a size on the table does not shrink with distance (issue #14).

    Every region, whatever its size, must also stand clear of the table margin by the
    depth noise (:func:`stands_clear`): the seed removes the table by a margin (Sec. 3.3,
    Fig. 3 c) and takes what is left above it as objects; a flat cable no higher than the
    margin leaves regions of noise there (issue #20's distractors)."""
    import cv2

    e1, e2 = table_basis(plane)

    def flat(o: DetectedObject) -> np.ndarray:
        return np.column_stack([o.footprint_w @ e1, o.footprint_w @ e2]).astype(np.float32)

    big = [flat(o) for o in objects if o.pixels >= p.min_area_px and len(o.footprint_w) >= 3]

    def apart(o: DetectedObject) -> bool:
        mine = flat(o)
        for hull in big:  # the gap between two convex polygons: vertex to polygon, both ways
            for a, b in ((mine, hull), (hull, mine)):
                c = b.reshape(-1, 1, 2)
                d = max(cv2.pointPolygonTest(c, (float(x), float(y)), True) for x, y in a)
                if d > -p.min_small_gap_m:
                    return False
        return True

    def keep(o: DetectedObject) -> bool:
        area = o.footprint_area_m2
        if area * 1e4 < p.min_footprint_cm2 or not stands_clear(o, p):
            return False
        if o.pixels >= p.min_area_px:
            return True
        dense = o.pixels * float(o.mean_w[2]) ** 2 / f2 >= p.min_small_fill * area
        return dense and float(o.extent_m[2]) >= p.min_small_height_m and apart(o)

    kept = [o for o in objects if keep(o)]
    for i, o in enumerate(kept, start=1):
        o.number = i
    return kept


def stands_clear(o: DetectedObject, p: DetectionParams) -> bool:
    """Whether an object's points stand clear of the table margin by the depth noise.

    Its points' median height above the table, less ``p.table_margin_m``, must be at
    least ``p.min_clearance_sigmas`` times the axial noise sigma(z) = a + b (z - 0.4)^2 of
    the sensor at the object's depth z (Nguyen, Izadi and Lovell, 3DIMPVT 2012, the
    Kinect v1's fit). Beyond the seed, whose table removal (Sec. 3.3, Fig. 3 c) keeps
    every point above the margin: where a surface lies at or below the margin, only the
    noise's upper tail is above it, and the median of that tail is 0.67 sigma over the
    margin (a half-normal's median), so such a region is noise on a flat thing (a 7 mm
    cable), not an object (issue #20's flat distractors).
    """
    if p.min_clearance_sigmas <= 0:
        return True
    z = float(o.mean_w[2])
    sigma = p.depth_sigma_a_m + p.depth_sigma_b_per_m * (z - 0.4) ** 2
    return o.median_height_m - p.table_margin_m >= p.min_clearance_sigmas * sigma


SQUARE_FOOTPRINT = 1.2  # footprint rectangles less elongated than this keep the PCA's w


def _width_ratio(uv: np.ndarray) -> float:
    """Narrowest over widest width of the (K, 2) points, over directions 2° apart."""
    th = np.radians(np.arange(0.0, 180.0, 2.0))
    widths = np.ptp(uv.astype(np.float64) @ np.stack([np.cos(th), np.sin(th)]), axis=0)
    return float(widths.min() / max(widths.max(), 1e-12))


def _points_map(depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(H, W, 3) camera-frame points X = z K⁻¹ (u, v, 1) of a depth map (Eq. 1)."""
    H, W = depth.shape
    z = depth.astype(np.float64)
    u = (np.arange(W) - K[0, 2]) / K[0, 0]
    v = (np.arange(H) - K[1, 2]) / K[1, 1]
    return np.stack([z * u[None, :], z * v[:, None], z], axis=2)


def _facing_from_footprint(
    o: DetectedObject,
    plane: np.ndarray,
    round_ratio: float = 0.9,
    box_fill: float = 0.9,
    faces: np.ndarray | None = None,
    params: DetectionParams | None = None,
) -> None:
    """Replace an object's p_π and w by those of its footprint on the table.

    Parameters
    ----------
    o : DetectedObject
        With ``footprint_w``, the convex hull of its region's points dropped onto π, and the
        seed's ``w_w`` / ``w_prime_w`` (Eq. 2 over the PCA axes); changed in place.
    plane : (4,) float
        The table plane π = [N_π, d], camera frame.
    round_ratio : float
        A near-square footprint (rectangle sides within :data:`SQUARE_FOOTPRINT`) whose
        hull's narrowest width is at least this fraction of its widest is round: w = the
        in-plane direction to the camera.
    box_fill : float
        A near-square, not round footprint whose hull covers at least this fraction of its
        rectangle is a box: w = the rectangle's side normal nearest the camera; below it, a
        blob: the seed's w stays.
    faces : (K, 3) or None
        The surface normals of the object's pixels (:func:`footprint.surface_normals`);
        where their side faces agree on a direction (:func:`footprint.side_direction`,
        thresholds from ``params``) the rectangle is taken in it and, unless the footprint
        is round, w is its side normal nearest the camera.
    params : DetectionParams or None
        The ``side_*`` thresholds (default: DetectionParams()).

    Returns
    -------
    None
        p_π := the footprint rectangle's centre; w := the rectangle side normal chosen as
        Eq. (2) chooses between x_π1 and x_π2 (each signed toward the camera, then the one
        nearer the camera's direction), but for the near-square cases above; w' = N_π × w.

    References
    ----------
    Seed 000, Sec. 3.4, Eq. (2) (w: the axis in the table plane nearest the direction of
    the camera) and Sec. 5.2 (the pattern "oriented along the side close to the direction
    of the multi-view system"); the rectangle: perception/footprint.py (robust minimum
    width, not minimum area). Measured choices: docs/perception.md, docs/parameters.md.
    """
    import cv2

    if len(o.footprint_w) < 3:
        return
    n = plane[:3]
    e1 = o.w_prime_w / np.linalg.norm(o.w_prime_w)
    e2 = np.cross(n, e1)
    uv = np.column_stack([o.footprint_w @ e1, o.footprint_w @ e2]).astype(np.float32)
    side_deg = None
    if faces is not None and len(faces):
        q = params or DetectionParams()
        side_deg = side_direction(
            faces, n, e1, e2, q.side_max_up, q.side_min_pixels, q.side_min_resultant
        )
    (cu, cv), (rw, rh), angle = footprint_rectangle(uv, side_deg)
    base = o.footprint_w[0] - (o.footprint_w[0] @ e1) * e1 - (o.footprint_w[0] @ e2) * e2
    p = base + cu * e1 + cv * e2
    a = np.radians(angle)
    axes = [np.cos(a) * e1 + np.sin(a) * e2, -np.sin(a) * e1 + np.cos(a) * e2]
    to_cam = -p - (-p @ n) * n
    to_cam /= max(np.linalg.norm(to_cam), 1e-12)
    axes = [ax if ax @ to_cam >= 0 else -ax for ax in axes]
    w = max(axes, key=lambda ax: float(ax @ to_cam))
    o.p_pi_w = p
    square = max(rw, rh) < SQUARE_FOOTPRINT * max(min(rw, rh), 1e-6)
    if square and _width_ratio(uv) >= round_ratio:
        # a round footprint has no telling side: the side close to the camera's
        # direction (Eq. 2's intent) is the one facing it, w = that direction itself
        w = to_cam if np.linalg.norm(to_cam) > 0.5 else o.w_w
    elif square and side_deg is None and cv2.contourArea(uv) < box_fill * rw * rh:
        # a near-square blob without telling side faces (its hull fills less of the
        # rectangle than a box does): the rectangle of its seen part has no telling sides,
        # and the seed's w (Eq. 2 over the PCA axes of its 3-D points) follows its own
        # axes better
        w = o.w_w
    # else the rectangle's sides are the object's own (its seen side faces, or a box's
    # outline), and its side nearest the camera (Eq. 2's rule, above) is the facing
    o.w_w = w / np.linalg.norm(w)
    o.w_prime_w = np.cross(n, o.w_w)


def _objects(frames: dict, labels: np.ndarray, n: int, K: np.ndarray) -> list[DetectedObject]:
    """Valid regions as objects, numbered 1..n left to right as the camera sees them."""
    if n == 0:
        return []
    # one pass over the label image: each region's pixel count and bounding box
    flat = np.flatnonzero(labels)
    lab = labels.reshape(-1)[flat]
    vs_all, us_all = np.divmod(flat, labels.shape[1])
    order_px = np.argsort(lab, kind="stable")
    bounds = np.searchsorted(lab[order_px], np.arange(1, n + 2))
    counts = np.diff(bounds)
    rows = np.nonzero(frames["valid"])[0]
    # left to right: the image column of each reference point (ties: by row, then label)
    p = frames["p_pi"][rows]
    u = K[0, 0] * p[:, 0] / p[:, 2] + K[0, 2]
    order = rows[np.lexsort((rows, u))] if rows.size else rows
    H, W = labels.shape
    out = []
    for number, r in enumerate(order, start=1):
        label = int(r) + 1
        sel = order_px[bounds[r] : bounds[r + 1]]
        vs, us = vs_all[sel], us_all[sel]
        out.append(
            DetectedObject(
                number=number,
                p_pi_w=frames["p_pi"][r].copy(),
                w_w=frames["w"][r].copy(),
                w_prime_w=frames["w_prime"][r].copy(),
                axes_w=frames["axes"][r].copy(),
                mean_w=frames["mean"][r].copy(),
                extent_m=frames["extent_m"][r].copy(),
                eigenvalues_m2=frames["eigenvalues"][r].copy(),
                pixels=int(counts[r]),
                bbox_px=(int(us.min()), int(vs.min()), int(us.max()), int(vs.max())),
                label=label,
                truncated=bool(
                    us.min() == 0 or vs.min() == 0 or us.max() == W - 1 or vs.max() == H - 1
                ),
            )
        )
    return out
