"""Small spatial maths on 3-vectors and unit quaternions (``quat_wxyz`` order: w, x, y, z).

Compiled with :func:`fourarm.jit.jit` (plain Python under ``NUMBA_DISABLE_JIT=1``); written
out element by element so that the summation order is fixed and the same in both modes.
"""

from __future__ import annotations

import math

import numpy as np

from fourarm.jit import jit


@jit
def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors."""
    a0, a1, a2 = a[0], a[1], a[2]
    b0, b1, b2 = b[0], b[1], b[2]
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


@jit
def dot3(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[0] + a[1] * b[1] + a[2] * b[2])


@jit
def norm3(a: np.ndarray) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@jit
def quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p * q (wxyz)."""
    pw, px, py, pz = p[0], p[1], p[2], p[3]
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    return np.array((
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ))


@jit
def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate = inverse of a unit quaternion."""
    return np.array((q[0], -q[1], -q[2], -q[3]))


@jit
def quat_from_axis_angle(v: np.ndarray) -> np.ndarray:
    """Unit quaternion of the rotation vector v (axis * angle, rad)."""
    th = norm3(v)
    if th < 1e-12:
        return np.array((1.0, 0.5 * v[0], 0.5 * v[1], 0.5 * v[2]))
    s = math.sin(0.5 * th) / th
    return np.array((math.cos(0.5 * th), s * v[0], s * v[1], s * v[2]))


@jit
def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (wxyz)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return np.array((
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    ))


@jit
def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q) v."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    # t = 2 q_vec x v ; v' = v + w t + q_vec x t
    tx = 2.0 * (y * v[2] - z * v[1])
    ty = 2.0 * (z * v[0] - x * v[2])
    tz = 2.0 * (x * v[1] - y * v[0])
    return np.array((
        v[0] + w * tx + (y * tz - z * ty),
        v[1] + w * ty + (z * tx - x * tz),
        v[2] + w * tz + (x * ty - y * tx),
    ))


@jit
def palm_normal(q: np.ndarray) -> np.ndarray:
    """z_o: the third column of R(q) (the palm normal is the tool frame's z axis)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return np.array((2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)))


@jit
def clip_norm(v: np.ndarray, limit: float) -> np.ndarray:
    """v scaled down so that ||v|| <= limit (direction kept)."""
    n = norm3(v)
    if n > limit and n > 0.0:
        return v * (limit / n)
    return v


@jit
def deadzone(x: float, width: float) -> float:
    """Continuous dead zone: 0 inside [-width, width], shifted linear outside."""
    if x > width:
        return x - width
    if x < -width:
        return x + width
    return 0.0


# Copies and fills written as loops: a numpy slice assignment (``a[i] = b``, ``a[:] = 0``)
# makes numba compile its broadcasting and error-message machinery at every place it appears
# (seconds of first compile each).


@jit
def copy1(dst: np.ndarray, src: np.ndarray) -> None:
    """``dst[:] = src`` for 1-D arrays of the same length."""
    for r in range(dst.shape[0]):
        dst[r] = src[r]


@jit
def copy2(dst: np.ndarray, src: np.ndarray) -> None:
    """``dst[:] = src`` for 2-D arrays of the same shape."""
    for i in range(dst.shape[0]):
        for r in range(dst.shape[1]):
            dst[i, r] = src[i, r]


@jit
def fill1(dst: np.ndarray, value: float) -> None:
    """``dst[:] = value`` for a 1-D array."""
    for r in range(dst.shape[0]):
        dst[r] = value


@jit
def fill2(dst: np.ndarray, value: float) -> None:
    """``dst[:] = value`` for a 2-D array."""
    for i in range(dst.shape[0]):
        for r in range(dst.shape[1]):
            dst[i, r] = value
