"""Detection on a live rig (seed Sec. 3.3): a Kinect frame with the projector blanked.

The system's own patterns never enter detection: the frame is taken with the projector
dark for that one capture, and what was shown is put back (the alternative, masking
what it projects, is not needed here).
"""

from __future__ import annotations

from camproj.calib.calibration import Calibration
from camproj.perception.detect import Detection, DetectionParams, detect
from camproj.rig.protocols import RGBDFrame, Rig


def capture_blanked(rig: Rig) -> RGBDFrame:
    """One Kinect frame with the projector dark; the bitmap shown before is restored."""
    kinect, projector = rig.kinect, rig.projector
    shown = projector.bitmap.copy()
    projector.blank()
    try:
        return kinect.capture()
    finally:
        projector.show(shown)


def detect_live(
    rig: Rig, cal: Calibration, params: DetectionParams | None = None
) -> tuple[RGBDFrame, Detection]:
    """Capture blanked, undistort with the calibration (the detection takes pinhole
    pixels: :meth:`Calibration.undistort_frame`) and detect
    (:func:`camproj.perception.detect.detect`); returns the undistorted frame."""
    frame = cal.undistort_frame(capture_blanked(rig))
    return frame, detect(frame, cal, params)
