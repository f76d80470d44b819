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
