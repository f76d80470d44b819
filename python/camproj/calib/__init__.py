"""Calibration: projected patterns, intrinsics, table plane, projector pose (seed 3.1, 3.2)."""
