"""Input checks shared by the feature modules.

Every error is a ``ValueError`` that names the argument it is about.
"""

from __future__ import annotations

import numbers

import numpy as np

QUAT_TOL = 1e-4
"""A pose's quaternion must have norm within ``1 ± QUAT_TOL`` (float32 storage is ~1e-7 off);
it is then renormalised. Anything further off is a bug upstream (e.g. xyzw/wxyz mix-ups)."""


def _shape_ok(actual: tuple[int, ...], shape: tuple[int | None, ...]) -> bool:
    if len(actual) != len(shape):
        return False
    return all(s is None or s == d for s, d in zip(shape, actual, strict=True))


def _shape_str(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"


def as_float_array(x, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """``x`` as a float64 array of ``shape`` (``None`` = any size), all finite."""
    try:
        a = np.asarray(x)
    except (TypeError, ValueError) as err:  # ragged nested lists
        raise ValueError(f"{name}: cannot be read as an array ({err})") from err
    if a.dtype == np.bool_ or not (
        np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)
    ):
        raise ValueError(f"{name}: expected real numbers, got dtype {a.dtype}")
    if not _shape_ok(a.shape, shape):
        raise ValueError(f"{name}: expected shape {_shape_str(shape)}, got {a.shape}")
    a = a.astype(np.float64)
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise ValueError(f"{name}: contains NaN or infinite values (first at index {tuple(bad)})")
    return a


def as_int_array(x, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """``x`` as an int64 array of ``shape``; floats (even integral ones) and bools are rejected."""
    a = np.asarray(x)
    if a.size == 0 and a.dtype != np.bool_:  # an empty list reads as float64
        a = a.astype(np.int64)
    if a.dtype == np.bool_ or not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"{name}: expected an integer array, got dtype {a.dtype}")
    if not _shape_ok(a.shape, shape):
        raise ValueError(f"{name}: expected shape {_shape_str(shape)}, got {a.shape}")
    return a.astype(np.int64)


def as_index(x, name: str) -> int:
    """A Python int from an int / numpy integer (bools rejected)."""
    if isinstance(x, bool) or not isinstance(x, numbers.Integral):
        raise ValueError(f"{name}: expected an int, got {type(x).__name__} {x!r}")
    return int(x)


def as_poses(x, name: str, n_steps: int) -> np.ndarray:
    """(T, 7) xyz + wxyz poses, finite, unit quaternions (renormalised); float64."""
    p = as_float_array(x, name, (n_steps, 7))
    norm = np.linalg.norm(p[:, 3:], axis=1)
    off = np.abs(norm - 1.0) > QUAT_TOL
    if off.any():
        t = int(np.argmax(off))
        raise ValueError(
            f"{name}: quaternion (wxyz, columns 3:7) at time step {t} has norm {norm[t]:.6g}, "
            f"not a unit quaternion (tolerance {QUAT_TOL:g})"
        )
    p[:, 3:] /= norm[:, None]
    return p
