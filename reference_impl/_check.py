"""Validation and conversion of user input at the public boundary.

Every public constructor funnels its arguments through these ``check_*`` functions, which
return float64 arrays with a leading batch dimension and raise :class:`ValueError` naming the
field and the offending value. Kernels behind the boundary assume valid input.

Magnitude domain: every coordinate and size (metres, or any unit) is at most :data:`MAX_LENGTH` in
magnitude and every radius and semi-axis at least :data:`MIN_SIZE`. Within it
the kernels' squares and products neither overflow nor underflow (they are exact to rounding at
both ends); beyond it a result could be ``inf`` or lose its sign, so such input is refused.
"""

from __future__ import annotations

import numpy as np

from .tolerance import tol

__all__ = [
    "MAX_LENGTH",
    "MIN_SIZE",
    "check_vectors",
    "check_scalars",
    "check_rotations",
    "broadcast_batch",
]


#: Largest magnitude of a coordinate or size accepted.
MAX_LENGTH = 1e50
#: Smallest radius or semi-axis accepted.
MIN_SIZE = 1e-50


def _check_magnitude(name: str, array: np.ndarray) -> None:
    if array.size and np.max(np.abs(array)) > MAX_LENGTH:
        raise ValueError(f"{name}: magnitudes above {MAX_LENGTH:g} are outside the supported domain, got "
                         f"{_describe(array.flat[np.argmax(np.abs(array))])}")


def _check_size(name: str, array: np.ndarray) -> None:
    small = (array > 0) & (array < MIN_SIZE)
    if np.any(small):
        raise ValueError(f"{name}: sizes below {MIN_SIZE:g} are outside the supported domain, got "
                         f"{_describe(array[small][0])}")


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
    _check_magnitude(name, array)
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
        if not allow_zero:  # a radius; a tiny half-length is a capsule of (almost) zero length, which is fine
            _check_size(name, out)
    _check_magnitude(name, out)
    return out, batched


def check_semi_axes(name: str, value) -> tuple[np.ndarray, bool]:
    """Validate positive semi-axes, shape (3,) or (N, 3)."""
    axes, batched = check_vectors(name, value)
    if np.any(axes <= 0):
        raise ValueError(f"{name}: every semi-axis must be > 0, got {_describe(axes[np.any(axes <= 0, axis=1)][0])}")
    _check_size(name, axes)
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


#: What :func:`check_volume_rows` found wrong, by its code.
PACKED_PROBLEMS = {
    1: "must be finite (no NaN or inf)",
    2: f"has a magnitude above {MAX_LENGTH:g}, outside the supported domain",
    3: f"ball radius must be > 0 (at least {MIN_SIZE:g}) for a sphere or capsule",
    4: "has_ellipsoid must be 0 or 1",
    5: f"rotation must be orthonormal with det +1 (within {tol.rotation:g})",
    6: f"semi-axes must be at least {MIN_SIZE:g}",
    7: "half-length must be >= 0",
}


def _volume_rows_kernel():
    from numba import njit

    rotation_tol = tol.rotation

    @njit(cache=True)
    def check(V):
        for i in range(V.shape[0]):
            for k in range(21):
                if not np.isfinite(V[i, k]):
                    return i, 1
                if abs(V[i, k]) > MAX_LENGTH:
                    return i, 2
            f = V[i, 4]
            if f != 0.0 and f != 1.0:
                return i, 4
            if V[i, 20] < 0:
                return i, 7
            if f == 0.0:
                if not V[i, 3] >= MIN_SIZE:
                    return i, 3
                continue
            if V[i, 3] < 0:
                return i, 3
            for k in range(14, 17):
                if not V[i, k] >= MIN_SIZE:
                    return i, 6
            for a in range(3):
                for b in range(3):
                    dot = 0.0
                    for r in range(3):
                        dot += V[i, 5 + 3 * r + a] * V[i, 5 + 3 * r + b]
                    if abs(dot - (1.0 if a == b else 0.0)) > rotation_tol:
                        return i, 5
            R = V[i, 5:14]
            det = (R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6])
                   + R[2] * (R[3] * R[7] - R[4] * R[6]))
            if abs(det - 1.0) > rotation_tol:
                return i, 5
        return -1, 0

    return check


_VOLUME_ROWS = None


def check_volume_rows(name: str, V: np.ndarray) -> None:
    """Validate rows of packed volumes (layout of :func:`reference_impl.distance.pack_volumes`) in one
    compiled pass: finite, within the magnitude domain, positive sizes, orthonormal rotations.

    Parameters
    ----------
    name : str
        Named in the error message.
    V : array, shape (N, 21)
        C-contiguous float64.

    Raises
    ------
    ValueError
        Naming the first bad row and what is wrong with it.
    """
    global _VOLUME_ROWS
    if _VOLUME_ROWS is None:
        _VOLUME_ROWS = _volume_rows_kernel()
    row, code = _VOLUME_ROWS(V)
    if row >= 0:
        raise ValueError(f"{name}: row {row} {PACKED_PROBLEMS[code]}")


_PACKED_SHAPES = ((3,), (), (), (3, 3), (3,), (3,))


def check_packed(name: str, packed, rows: bool = True) -> list[np.ndarray]:
    """Validate a packed batch ``(center, ball_radius, has_ellipsoid, rotation, semi_axes, half_vector)``.

    Parameters
    ----------
    name : str
        Named in error messages.
    packed : sequence of 6 arrays
    rows : bool
        Also check every row's values (:func:`check_volume_rows`); otherwise only the arrays' number,
        shapes, types and lengths.

    Returns
    -------
    list of arrays
        C-contiguous, float64 (``has_ellipsoid``: bool), each with leading dimension N.
    """
    if not isinstance(packed, (tuple, list)) or len(packed) != 6:
        raise ValueError(f"{name}: expected the 6 arrays of reference_impl.distance.pack, got {type(packed).__name__}")
    arrays = [np.ascontiguousarray(x) for x in packed]
    c, r, flag, rot, axes, hv = arrays
    n = len(c)
    typed = (flag.dtype == np.bool_ and c.dtype == r.dtype == rot.dtype == axes.dtype == hv.dtype == np.float64)
    if not (typed and c.shape == axes.shape == hv.shape == (n, 3) and r.shape == flag.shape == (n,)
            and rot.shape == (n, 3, 3)):
        arrays = _convert_packed(name, packed)  # the slow path: converts, or says what is wrong
        c, r, flag, rot, axes, hv = arrays
    if rows:
        V = np.zeros((n, 21))
        V[:, 0:3], V[:, 3], V[:, 4], V[:, 5:14], V[:, 14:17], V[:, 17:20] = c, r, flag, rot.reshape(n, 9), axes, hv
        check_volume_rows(name, V)
    return arrays


def _convert_packed(name: str, packed) -> list[np.ndarray]:
    arrays = []
    for k, (value, tail) in enumerate(zip(packed, _PACKED_SHAPES, strict=True)):
        array = np.asarray(value)
        if k == 2:
            if array.dtype != np.bool_:
                raise ValueError(f"{name}: has_ellipsoid must be a bool array, got dtype {array.dtype}")
        elif array.dtype.kind not in "fiu":
            raise ValueError(f"{name}: array {k} must be numbers, got dtype {array.dtype}")
        if array.shape[1:] != tail or array.ndim != len(tail) + 1:
            expected = ", ".join(["N", *map(str, tail)])
            raise ValueError(f"{name}: array {k} must have shape ({expected}), got {array.shape}")
        arrays.append(np.ascontiguousarray(array, dtype=np.bool_ if k == 2 else np.float64))
    lengths = [len(a) for a in arrays]
    if len(set(lengths)) > 1:
        raise ValueError(f"{name}: arrays of different lengths {lengths}")
    return arrays


def check_indices(name: str, value) -> np.ndarray:
    """Integer row indices, shape (P,), as int64 (floats are refused, never truncated)."""
    if type(value) is np.ndarray and value.dtype == np.int64 and value.flags.c_contiguous:
        return value
    array = np.asarray(value)
    if array.dtype.kind not in "iu" and not (array.size == 0 and array.dtype.kind == "f"):
        raise ValueError(f"{name}: expected integer indices, got dtype {array.dtype} ({_describe(array)})")
    return np.ascontiguousarray(array, dtype=np.int64)


def check_volumes(V: np.ndarray) -> None:
    """Validate the rows of an array of packed volumes (see :func:`reference_impl.distance.pack_volumes`)."""
    check_volume_rows("volumes", V)
