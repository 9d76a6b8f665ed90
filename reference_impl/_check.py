"""Validation and conversion of user input at the public boundary.

Every public constructor funnels its arguments through these ``check_*`` functions, which
return float64 arrays with a leading batch dimension and raise :class:`ValueError` naming the
field and the offending value. Kernels behind the boundary assume valid input.
"""

from __future__ import annotations

import numpy as np

from .tolerance import tol

__all__ = [
    "check_vectors",
    "check_scalars",
    "check_rotations",
    "broadcast_batch",
]


def _describe(value) -> str:
    text = np.array2string(np.asarray(value), threshold=12, precision=6)
    return text if len(text) < 200 else text[:197] + "..."


def _as_float_array(name: str, value) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected numbers, got {value!r}") from exc
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: must be finite (no NaN or inf), got {_describe(array)}")
    return array


def check_vectors(name: str, value) -> tuple[np.ndarray, bool]:
    """Validate a point or a batch of points.

    Parameters
    ----------
    name : str
        Field name used in error messages.
    value : array-like, shape (3,) or (N, 3)

    Returns
    -------
    vectors : array, shape (N, 3)
    batched : bool
        Whether the input had a batch dimension.
    """
    array = _as_float_array(name, value)
    if array.ndim == 1 and array.shape == (3,):
        return array.reshape(1, 3).copy(), False
    if array.ndim == 2 and array.shape[1] == 3:
        return array.copy(), True
    raise ValueError(f"{name}: expected shape (3,) or (N, 3), got shape {array.shape}")


def check_scalars(name: str, value, *, positive: bool, allow_zero: bool = False) -> tuple[np.ndarray, bool]:
    """Validate a scalar or a batch of scalars.

    Parameters
    ----------
    name : str
        Field name used in error messages.
    value : float or array-like, shape (N,)
    positive : bool
        Require ``value > 0`` (or ``>= 0`` with ``allow_zero``).
    allow_zero : bool

    Returns
    -------
    scalars : array, shape (N,)
    batched : bool
    """
    array = _as_float_array(name, value)
    if array.ndim == 0:
        out, batched = array.reshape(1).copy(), False
    elif array.ndim == 1:
        out, batched = array.copy(), True
    else:
        raise ValueError(f"{name}: expected a scalar or shape (N,), got shape {array.shape}")
    if positive:
        bad = out < 0 if allow_zero else out <= 0
        if np.any(bad):
            rule = ">= 0" if allow_zero else "> 0"
            raise ValueError(f"{name}: must be {rule}, got {_describe(out[bad][0])}")
    return out, batched


def check_semi_axes(name: str, value) -> tuple[np.ndarray, bool]:
    """Validate positive semi-axes, shape (3,) or (N, 3)."""
    axes, batched = check_vectors(name, value)
    if np.any(axes <= 0):
        raise ValueError(f"{name}: every semi-axis must be > 0, got {_describe(axes[np.any(axes <= 0, axis=1)][0])}")
    return axes, batched


def check_rotations(name: str, value) -> tuple[np.ndarray, bool]:
    """Validate a rotation matrix or a batch of them.

    Parameters
    ----------
    name : str
    value : array-like, shape (3, 3) or (N, 3, 3)
        Columns are the local x, y, z axes expressed in the world frame.

    Returns
    -------
    rotations : array, shape (N, 3, 3)
    batched : bool
    """
    array = _as_float_array(name, value)
    if array.shape == (3, 3):
        out, batched = array.reshape(1, 3, 3).copy(), False
    elif array.ndim == 3 and array.shape[1:] == (3, 3):
        out, batched = array.copy(), True
    else:
        raise ValueError(f"{name}: expected shape (3, 3) or (N, 3, 3), got shape {array.shape}")
    gram_error = np.abs(np.einsum("nki,nkj->nij", out, out) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(out) if len(out) else np.zeros(0)
    bad = (gram_error > tol.rotation) | (np.abs(det - 1.0) > tol.rotation)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ValueError(
            f"{name}: must be orthonormal with det +1 (within {tol.rotation:g}); "
            f"entry {i} has |R^T R - I| = {gram_error[i]:.3g}, det = {det[i]:.12g}"
        )
    return out, batched


def broadcast_batch(kind: str, fields: dict[str, tuple[np.ndarray, bool]]) -> tuple[dict[str, np.ndarray], bool]:
    """Bring checked fields to one common batch size.

    Unbatched fields broadcast against batched ones; batched fields must agree on N.

    Returns
    -------
    arrays : dict of name -> array with leading dimension N
    batched : bool
        True if any field was batched.
    """
    sizes = {name: len(array) for name, (array, batched) in fields.items() if batched}
    batched = bool(sizes)
    n = 1
    if sizes:
        distinct = set(sizes.values())
        if len(distinct) > 1:
            detail = ", ".join(f"{k} has N={v}" for k, v in sizes.items())
            raise ValueError(f"{kind}: mismatched batch sizes ({detail})")
        n = distinct.pop()
    out = {}
    for name, (array, was_batched) in fields.items():
        out[name] = array if was_batched else np.repeat(array, n, axis=0)
    return out, batched
