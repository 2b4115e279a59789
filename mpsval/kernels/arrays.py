"""Argument checks shared by the kernel wrappers and their NumPy twins, and the CSR
neighbour list type. Pure NumPy: importable without the compiled extension."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mpsval.kernels.constants import INFO_BAD_CSR, INFO_MESSAGES


def checked_array(name: str, value, shape: tuple[int, ...], dtype) -> np.ndarray:
    """An ndarray of exactly this dtype and shape, C-contiguous (so that f2py passes it uncopied)."""
    if not isinstance(value, np.ndarray):
        raise TypeError(f"{name} must be a numpy.ndarray, got {type(value).__name__}")
    if value.dtype != dtype:
        raise TypeError(f"{name} must have dtype {np.dtype(dtype).name}, got {value.dtype}")
    if value.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {value.shape}")
    if not value.flags.c_contiguous:
        raise ValueError(f"{name} must be C-contiguous (use numpy.ascontiguousarray)")
    return value


def float_array(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    value = checked_array(name, value, shape, np.float64)
    if not np.isfinite(value).all():
        raise ValueError(f"{name} contains NaN or Inf")
    return value


def int_array(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    return checked_array(name, value, shape, np.int64)


def float_vector(name: str, value) -> np.ndarray:
    if not isinstance(value, np.ndarray) or value.ndim != 1:
        raise ValueError(f"{name} must be a one-dimensional numpy.ndarray")
    return float_array(name, value, value.shape)


def positive(name: str, value) -> float:
    """A positive, finite float, or a ValueError naming the parameter."""
    number = float(value)
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return number


def positions(pos) -> np.ndarray:
    """Checks an ``(n, dim)`` float64 C-ordered position array with dim in {2, 3}."""
    if not isinstance(pos, np.ndarray):
        raise TypeError(f"pos must be a numpy.ndarray, got {type(pos).__name__}")
    if pos.ndim != 2 or pos.shape[1] not in (2, 3):
        raise ValueError(f"pos must have shape (n, dim) with dim 2 or 3, got {pos.shape}")
    return float_array("pos", pos, pos.shape)


class CSRError(ValueError):
    """A neighbour list whose offsets or indices are inconsistent."""


@dataclass(frozen=True)
class Neighbours:
    """CSR neighbour list: row i is ``indices[offsets[i]:offsets[i+1]]`` (0-based, ascending),
    every j != i with ``|r_j - r_i| <= radius``. Built once per step, reused by every operator
    whose kernel radius does not exceed ``radius``."""

    offsets: np.ndarray
    indices: np.ndarray
    radius: float

    def __post_init__(self):
        offsets, indices = self.offsets, self.indices
        if not isinstance(offsets, np.ndarray) or offsets.ndim != 1 or offsets.size < 1:
            raise ValueError("offsets must be a one-dimensional numpy.ndarray of length n + 1")
        int_array("offsets", offsets, offsets.shape)
        if not isinstance(indices, np.ndarray) or indices.ndim != 1:
            raise ValueError("indices must be a one-dimensional numpy.ndarray")
        int_array("indices", indices, indices.shape)
        positive("radius", self.radius)
        n = offsets.size - 1
        consistent = (offsets[0] == 0 and offsets[-1] == indices.size and bool((np.diff(offsets) >= 0).all())
                      and (indices.size == 0 or (indices.min() >= 0 and indices.max() < n)))
        if not consistent:
            raise CSRError(f"neighbour list: {INFO_MESSAGES[INFO_BAD_CSR]}")

    @property
    def n(self) -> int:
        return self.offsets.size - 1

    @property
    def nnz(self) -> int:
        return self.indices.size

    def rows(self) -> np.ndarray:
        """Destination particle of every entry (the CSR row index expanded)."""
        return np.repeat(np.arange(self.n, dtype=np.int64), np.diff(self.offsets))
