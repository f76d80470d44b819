"""Perception on recorded RGB-D data: PNG pairs, PCD clouds, frame directories, and a
support plane from depth alone when there is no projector calibration (docs/recorded.md)."""
