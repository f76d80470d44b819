"""Calibration: projected patterns, intrinsics, table plane, projector extrinsics (seed Sec. 3.1-3.2)."""
