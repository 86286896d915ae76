"""Stability of the sampled impedance loops: which parameter combinations a 200 Hz (or any)
controller can run without oscillating.

The arm loops are sampled: every control period ``T`` the strategy reads the palm, computes a
wrench and holds it (zero-order hold) until the next tick. Along one direction the palm is a
mass ``m`` (the arm's effective mass there) driven by the held force, so with the state
(position error e, velocity v) the exact discretisation is

    e[k+1] = e[k] + T v[k] + T² / (2 m) F[k],    v[k+1] = v[k] + T / m F[k].

- Eq. 3 with eq. 7 (the DS impedance tracking a linear DS of gain a): along the desired
  velocity F = d1 (xdot_d - v) and xdot_d = -a e, so F = -d1 a e - d1 v; across it
  F = -d2 v (the desired velocity has no component there; a = 0).
- Eq. 4 (orientation PD with omega_d = k_omega zeta): linearised, T_c = -(K_o + D_o k_omega)
  theta - D_o omega on an inertia I.

The loop is stable when the spectral radius of the closed-loop matrix is below 1. The bound is
a model: one direction at a time, the smallest effective mass (``arm.effective_mass_min_kg``),
no contact. On the twin it predicts the measured threshold (d1 T ~ 3 kg, i.e. m ~ 1.5 kg):
tested in ``tests/test_safety.py``.
"""

from __future__ import annotations

import numpy as np

from fourarm.params.model import Params


def sampled_spectral_radius(mass: float, stiffness: float, damping: float,
                            dt_s: float) -> float:
    """Spectral radius of the sampled loop ``mass`` (kg or kg·m²) under the held force
    ``-stiffness e - damping v`` (N/m and N·s/m, or the rotational units) at period ``dt_s``.
    Below 1: asymptotically stable (a pure damper, stiffness 0, has the neutral pole 1 of
    the position, which is not counted)."""
    phi = np.array(((1.0, dt_s), (0.0, 1.0)))
    gamma = np.array(((dt_s * dt_s / (2.0 * mass),), (dt_s / mass,)))
    closed = phi - gamma @ np.array(((stiffness, damping),))
    if stiffness == 0.0:  # the position is not fed back: only the velocity pole matters
        return abs(float(closed[1, 1]))
    return float(max(abs(np.linalg.eigvals(closed))))


def stability_problems(p: Params) -> list[str]:
    """Why the sampled loops of ``p`` would be unstable (empty when they are not): eq. 3
    along (d1 with each of A, A^C, A^D) and across (d2) the desired velocity, and eq. 4 on
    each axis. Each message names the keys and the bound."""
    a, c, dt = p.arm, p.coordination, p.timing.control_dt_s
    m, inertia = a.effective_mass_min_kg, a.effective_inertia_min_kg_m2
    d1, d2 = a.damping_task_n_s_per_m, a.damping_orthogonal_n_s_per_m
    problems = []
    gains = (("arm.attractor_gain_per_s", a.attractor_gain_per_s),
             ("coordination.center_gain_per_s", c.center_gain_per_s),
             ("coordination.distance_gain_per_s", c.distance_gain_per_s))
    worst = max((max(g), key) for key, g in gains)
    rho = sampled_spectral_radius(m, d1 * worst[0], d1, dt)
    if rho >= 1.0:
        problems.append(
            f"arm.damping_task_n_s_per_m = {d1:g} with timing.control_dt_s = {dt:g} and "
            f"{worst[1]} = {worst[0]:g}: the sampled DS impedance loop (eq. 3) is unstable "
            f"(spectral radius {rho:.3f} >= 1 for the effective mass "
            f"arm.effective_mass_min_kg = {m:g}); keep d1 * control_dt below about "
            f"{2 * m:.2f} kg")
    rho = sampled_spectral_radius(m, 0.0, d2, dt)
    if rho >= 1.0:
        problems.append(
            f"arm.damping_orthogonal_n_s_per_m = {d2:g} with timing.control_dt_s = {dt:g}: "
            f"the sampled damping across the motion (eq. 3) is unstable (|1 - d2 T / m| = "
            f"{rho:.2f} >= 1 for arm.effective_mass_min_kg = {m:g}); keep d2 * control_dt "
            f"below {2 * m:.2f} kg")
    k_w = a.orientation_gain_k_omega_per_s
    for axis, (k_o, d_o) in enumerate(zip(a.orientation_stiffness_nm_per_rad,
                                          a.orientation_damping_nm_s_per_rad, strict=True)):
        rho = sampled_spectral_radius(inertia, k_o + d_o * k_w, d_o, dt)
        if rho >= 1.0:
            problems.append(
                f"arm.orientation_damping_nm_s_per_rad[{axis}] = {d_o:g} and "
                f"arm.orientation_stiffness_nm_per_rad[{axis}] = {k_o:g} with "
                f"timing.control_dt_s = {dt:g}: the sampled orientation loop (eq. 4) is "
                f"unstable (spectral radius {rho:.2f} >= 1 for "
                f"arm.effective_inertia_min_kg_m2 = {inertia:g})")
    return problems
