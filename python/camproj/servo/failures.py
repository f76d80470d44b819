"""A named failure of the grasping stage that stopped the arm (seed Sec. 4)."""

from __future__ import annotations

from camproj.errors import CamprojError


class GraspFailure(CamprojError):
    """A named failure that stopped the arm."""

    def __init__(self, reason: str, detail: str = "") -> None:
        self.reason = reason
        super().__init__(f"{reason}{': ' + detail if detail else ''}")


class FaultStop(GraspFailure):
    """A fault found in the sensor data (a person too close, a sensor reading that
    cannot be): the arm is stopped and the trial ends there; no other goal is tried.
    ``reason`` is the named state entered (``docs/reliability.md``)."""
