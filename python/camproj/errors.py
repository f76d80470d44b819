"""Named failures. The CLI turns an :class:`InputError` into one line and exit status 2."""

from __future__ import annotations


class CamprojError(Exception):
    """Base of every error camproj raises on purpose."""


class InputError(CamprojError, ValueError):
    """Bad user input (a scene file, a calibration, an image): names the field at fault.

    ``field`` is a dotted path into the input, e.g. ``objects[2].radius``, and
    ``source`` the file it came from, when there is one.
    """

    def __init__(self, field: str, message: str, source: str | None = None) -> None:
        self.field = field
        self.message = message
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field}: {message}")


class SceneError(InputError):
    """A scene file that cannot be used as it is (schema, geometry, or an unknown key)."""


REASONS = ("projector blocked", "scene too dark", "board off the table", "board not found")


class CalibrationError(CamprojError):
    """The calibration could not be completed; nothing was returned or written.

    ``reason`` is one of :data:`REASONS`: ``"projector blocked"`` (the projector's
    light makes no difference in the camera image), ``"scene too dark"`` (the camera
    image is too dark to find a board), ``"board off the table"`` (the projected board
    falls partly outside the table or where the depth has no reading), ``"board not
    found"`` (any other failure to find a checkerboard).
    """

    def __init__(self, reason: str, message: str) -> None:
        if reason not in REASONS:
            raise ValueError(f"CalibrationError: unknown reason {reason!r} (one of {REASONS})")
        self.reason = reason
        self.message = message
        super().__init__(f"calibration failed ({reason}): {message}")
