"""The argument checks of ``bindings/ndarray.hpp``, for the numpy twins: the same
exceptions for the same bad input (TypeError for a non-array or a wrong dtype,
ValueError for a wrong rank, shape or layout, or a read-only output)."""

from __future__ import annotations

import numpy as np


def require(
    a: object, name: str, dtype: type, shape: tuple | int, writable: bool = False
) -> np.ndarray:
    """``a`` as checked; ``shape`` lists each axis's extent (-1: any), or is just the rank."""
    if not isinstance(a, np.ndarray):
        raise TypeError(f"{name}: expected a numpy.ndarray of {np.dtype(dtype)}, got {type(a)}")
    if a.dtype != np.dtype(dtype):
        raise TypeError(f"{name}: expected dtype {np.dtype(dtype)}, got {a.dtype}")
    dims = (-1,) * shape if isinstance(shape, int) else tuple(shape)
    if a.ndim != len(dims):
        raise ValueError(f"{name}: expected {len(dims)} dimensions, got shape {a.shape}")
    for axis, extent in enumerate(dims):
        if extent >= 0 and a.shape[axis] != extent:
            raise ValueError(f"{name}: axis {axis} must have length {extent}, got {a.shape}")
    if not a.flags.c_contiguous:
        raise ValueError(f"{name}: array must be C-contiguous (use numpy.ascontiguousarray)")
    if writable and not a.flags.writeable:
        raise ValueError(f"{name}: array must be writable")
    return a
