"""The control laws of §2, as pure functions of (command, feedback, parameters).

Equation numbers refer to ``shared/paper/method.md``. Each law is one function, compiled by
:func:`fourarm.jit.jit` and called by the strategies (``fourarm.strategies``) on every tick, in
the closed loop as on hardware; the arithmetic is written out so that its order is fixed.
Frames: every vector is in the world frame (= the right robot's base frame) unless its name
says otherwise.
"""

from __future__ import annotations

import math

import numpy as np

from fourarm.control.spatial import (
    clip_norm,
    dot3,
    norm3,
    palm_normal,
    quat_conj,
    quat_from_axis_angle,
    quat_mul,
    quat_rotate,
)
from fourarm.jit import jit

# --------------------------------------------------------------------------- eq. 3


@jit
def damping_direction(prev_e: np.ndarray, xdot_d: np.ndarray, min_speed: float) -> np.ndarray:
    """First eigenvector of D (unit, along the desired velocity).

    Kept unchanged when ||xdot_d|| <= min_speed (lab code: 1e-6), so that D does not jump
    when the desired velocity vanishes.
    """
    n = norm3(xdot_d)
    if n <= min_speed:
        return prev_e
    return xdot_d / n


@jit
def damping_matrix(e: np.ndarray, d1: float, d2: float) -> np.ndarray:
    """D = Q diag(d1, d2, d2) Q^T with Q's first column e (eq. 3).

    With equal eigenvalues on the two orthogonal axes, the Gram-Schmidt completion of Q does not
    matter and D = d2 I + (d1 - d2) e e^T exactly.
    """
    return d2 * np.eye(3) + (d1 - d2) * np.outer(e, e)


@jit
def ds_impedance_force(
    xdot_d: np.ndarray, xdot: np.ndarray, e: np.ndarray, d1: float, d2: float
) -> np.ndarray:
    """Eq. 3: F_c = D (xdot_d - xdot) = d1 xdot_d - D xdot (N), with D from ``damping_matrix``."""
    err = xdot_d - xdot
    # D err = d2 err + (d1 - d2) (e . err) e, without building D.
    return d2 * err + (d1 - d2) * dot3(e, err) * e


# --------------------------------------------------------------------------- eq. 4 + Appendix B


@jit
def alignment_error(z_o: np.ndarray, z_od: np.ndarray) -> np.ndarray:
    """Axis-angle vector zeta~ of the rotation R~ that aligns z_o with z_o,d (Appendix B).

    Appendix B builds R~ with Rodrigues' formula from c = z_o . z_o,d, k = z_o x z_o,d,
    s = ||k||; the printed ``I + sK + (1 - c)K^2`` is Rodrigues' formula only with K = [k/s]x
    (our reading: the text dropped the normalisation). Converting that R~ back to axis-angle
    gives atan2(s, c) k / s, which we compute directly. For antiparallel vectors any axis
    orthogonal to z_o is valid; we take the one closest to the world x axis.
    """
    kx = z_o[1] * z_od[2] - z_o[2] * z_od[1]
    ky = z_o[2] * z_od[0] - z_o[0] * z_od[2]
    kz = z_o[0] * z_od[1] - z_o[1] * z_od[0]
    s = math.sqrt(kx * kx + ky * ky + kz * kz)
    c = dot3(z_o, z_od)
    if s < 1e-9:
        if c > 0.0:
            return np.zeros(3)
        # antiparallel: rotate by pi about an axis orthogonal to z_o
        ref = np.array((1.0, 0.0, 0.0)) if abs(z_o[0]) < 0.9 else np.array((0.0, 1.0, 0.0))
        axis = ref - dot3(ref, z_o) * z_o
        return math.pi * axis / norm3(axis)
    angle = math.atan2(s, c)
    f = angle / s
    return np.array((f * kx, f * ky, f * kz))


@jit
def alignment_angular_velocity(
    quat_wxyz: np.ndarray, zeta: np.ndarray, k_omega: float, clip_rad: float
) -> np.ndarray:
    """omega_d,zeta of Appendix B (world frame, rad/s).

    Q~ = quaternion of zeta~ (clipped to ``clip_rad``, lab code), Q_d = Q~ * Q,
    Q_omega = k_omega Q^-1 * (Q_d - Q); its vector part is omega_d,zeta in the end-effector
    frame (reading 10), rotated back to the world frame with Q.
    """
    zeta = clip_norm(zeta, clip_rad)
    q = quat_wxyz
    q_d = quat_mul(quat_from_axis_angle(zeta), q)
    q_w = quat_mul(quat_conj(q), q_d - q)
    omega_ee = k_omega * q_w[1:]
    return quat_rotate(q, omega_ee)


@jit
def orientation_torque(
    zeta: np.ndarray,
    omega_d: np.ndarray,
    omega: np.ndarray,
    k_o: np.ndarray,
    d_o: np.ndarray,
) -> np.ndarray:
    """Eq. 4: T_c = K_o zeta~ + D_o (omega_d - omega) (N·m), K_o, D_o diagonal (3,)."""
    return k_o * zeta + d_o * (omega_d - omega)


@jit
def orientation_command(
    quat_wxyz: np.ndarray,
    z_od: np.ndarray,
    omega_h_world: np.ndarray,
    omega: np.ndarray,
    k_o: np.ndarray,
    d_o: np.ndarray,
    k_omega: float,
    clip_rad: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 4 with Appendix B's omega_d = omega_d,zeta + omega_d,h. Returns (T_c, omega_d)."""
    z_o = palm_normal(quat_wxyz)
    zeta = alignment_error(z_o, z_od)
    omega_d = alignment_angular_velocity(quat_wxyz, zeta, k_omega, clip_rad) + omega_h_world
    return orientation_torque(zeta, omega_d, omega, k_o, d_o), omega_d


# --------------------------------------------------------------------------- eq. 6


@jit
def platform_torque(
    tau_d: np.ndarray, xi: np.ndarray, xi_dot: np.ndarray, k_m: np.ndarray, d_m: np.ndarray
) -> np.ndarray:
    """Eq. 6: tau_M,c = tau_d - K_M xi - D_M xi_dot (K_M, D_M diagonal, SI)."""
    return tau_d - k_m * xi - d_m * xi_dot


# --------------------------------------------------------------------------- eq. 7, 10, 16


@jit
def linear_ds(gain: np.ndarray, attractor: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Eq. 7 / 16: xdot_d = A (x_d - x), A diagonal (3,)."""
    return gain * (attractor - x)


# --------------------------------------------------------------------------- eq. 31


@jit
def smooth_step(x: float, a: float, b: float) -> float:
    """Eq. 31: 0 below a, 1 above b, (1 - cos(pi (x - a)/(b - a)))/2 in between."""
    if x < a:
        return 0.0
    if x > b:
        return 1.0
    return 0.5 * (1.0 - math.cos(math.pi * (x - a) / (b - a)))


@jit
def modulated_target_forces(
    xdot_d_center: np.ndarray,
    n_left: np.ndarray,
    n_right: np.ndarray,
    d1_left: float,
    d1_right: float,
    f_t: float,
    a: float,
    b: float,
) -> tuple[float, float]:
    """C+F target forces (F_T^{C,L}, F_T^{C,R}) of Appendix B, as we read them (reading 7).

    Printed: F_T^{C,L} = F_T (1 + Y_ab(d1^R xdot_d^C.n^R + 30)), which read literally pins both
    targets at 2 F_T. The text and the lab code mean: alpha_i = Y_ab(d1^i xdot_d^C . n^i + F_T)
    is how much of robot i's inward force survives the coordinated motion; the *other* robot's
    target is F_T (2 - alpha_i): F_T at rest, rising smoothly to 2 F_T when robot i's net inward
    force falls from b to a.
    """
    alpha_r = smooth_step(d1_right * dot3(xdot_d_center, n_right) + f_t, a, b)
    alpha_l = smooth_step(d1_left * dot3(xdot_d_center, n_left) + f_t, a, b)
    return f_t * (2.0 - alpha_r), f_t * (2.0 - alpha_l)


# --------------------------------------------------------------------------- saturations


@jit
def saturate_speed(xdot_d: np.ndarray, limit: float) -> np.ndarray:
    """Bound ||xdot_d|| (lab code: 0.3 m/s individual, 0.4 m/s coordinated)."""
    return clip_norm(xdot_d, limit)


@jit
def saturate_wrench(v: np.ndarray, limit: float) -> np.ndarray:
    """A force or torque (3,) bounded to ``||v|| <= limit`` (safety layer, ours; not in the
    paper), direction kept. Finite for any input: each entry is first clamped to
    ``[-limit, limit]`` (an infinite entry becomes the bound, NaN becomes 0)."""
    c = np.empty(3)
    for r in range(3):
        e = v[r]
        c[r] = 0.0 if math.isnan(e) else min(max(e, -limit), limit)
    return clip_norm(c, limit)


@jit
def limit_descent(xdot_d: np.ndarray, z: float, z_min: float, dt_s: float) -> np.ndarray:
    """Minimum palm height (lab code: 0.15 m): never command a descent that would cross z_min
    within one control period; at or below z_min, no descent at all."""
    floor = min((z_min - z) / dt_s, 0.0)
    if xdot_d[2] < floor:
        out = xdot_d.copy()
        out[2] = floor
        return out
    return xdot_d


@jit
def clip_symmetric(v: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Element-wise clip to [-limit, limit] (reflected-torque and input limits)."""
    return np.minimum(np.maximum(v, -limit), limit)
