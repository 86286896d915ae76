"""The virtual participant's legs, every control tick: impedances around the neural equilibrium
command, bounded by fatigue-limited capacity, with signal-dependent noise.

Constants: :func:`leg_constants` from ``ParticipantParams`` and its ``tuning``. Sources
(``docs/virtual-participant.md``): leg stiffness rising with activation (Hogan 1984;
stiffness gain at MVC), damping as a fixed time constant times stiffness, passive stiffening
beyond the foot's anatomical yaw range, three-compartment fatigue per joint group
(:func:`fourarm.operator.motor.fatigue_step`), signal-dependent noise (Harris & Wolpert 1998).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fourarm.jit import as_record, jit
from fourarm.operator.motor import FatigueRates, fatigue_step, signal_dependent_noise

RIGHT = 1


class LegConstants(NamedTuple):
    """A participant's legs (2 feet x 5 joint groups, xi order; SI units)."""

    dt_s: float  # control period
    stiffness_gain_at_mvc: float  # K = K0 (1 + g activation)
    yaw_range_rad: float  # internal rotation range; external is twice as large
    motor_noise_k: float
    stiffness_0: np.ndarray  # (5,) K0 (N/m, N·m/rad)
    stiffness_cap: np.ndarray  # (5,)
    damping_time_s: np.ndarray  # (5,)
    mvc: np.ndarray  # (5,) maximal voluntary force/torque
    noise_floor: np.ndarray  # (5,)
    fatigue_rate_per_s: np.ndarray  # (2, 5)
    recovery_rate_per_s: np.ndarray  # (2, 5)
    fatigue_recruitment_per_s: float  # L_D (FatigueRates)
    fatigue_relaxation_per_s: float  # L_R
    fatigue_rest_recovery_factor: float  # r
    ankle_damping_cap: float  # N·m·s/rad (pitch, roll, yaw)
    yaw_command_beyond_rad: float  # how far past its range the yaw command may aim
    yaw_stiffening_scale_rad: float  # e-folding angle of the passive stiffening
    yaw_stiffening_nm: float  # its torque scale


def leg_constants(pp, dt_s: float) -> np.ndarray:
    """The legs of participant ``pp`` (:class:`ParticipantParams`, its ``tuning``): a
    one-element :class:`LegConstants` record array."""
    tu = pp.tuning
    fa, ra = pp.fatigue_ankle_per_s
    fk, rk = pp.fatigue_hip_knee_per_s
    return as_record(LegConstants(
        dt_s=dt_s, stiffness_gain_at_mvc=pp.stiffness_gain_at_mvc,
        yaw_range_rad=math.radians(pp.yaw_range_deg), motor_noise_k=pp.motor_noise_k,
        stiffness_0=np.array(pp.leg_stiffness, dtype=float),
        stiffness_cap=np.array(tu.leg_stiffness_cap) * (1.0 + pp.stiffness_gain_at_mvc),
        damping_time_s=np.array(tu.leg_damping_time_s, dtype=float),
        mvc=np.array(pp.mvc_foot) * pp.strength_scale,
        noise_floor=pp.force_noise_floor_n * np.array(tu.noise_floor_scale, dtype=float),
        fatigue_rate_per_s=np.tile(np.array((fk, fk, fa, fa, fa)) * pp.fatigue_scale, (2, 1)),
        recovery_rate_per_s=np.tile(np.array((rk, rk, ra, ra, ra)), (2, 1)),
        fatigue_recruitment_per_s=tu.fatigue_recruitment_per_s,
        fatigue_relaxation_per_s=tu.fatigue_relaxation_per_s,
        fatigue_rest_recovery_factor=tu.fatigue_rest_recovery_factor,
        ankle_damping_cap=tu.ankle_damping_cap,
        yaw_command_beyond_rad=math.radians(tu.yaw_command_beyond_deg),
        yaw_stiffening_scale_rad=math.radians(tu.yaw_stiffening_scale_deg),
        yaw_stiffening_nm=tu.yaw_stiffening_nm))


class LegState(NamedTuple):
    """What the legs remember (a record, updated in place)."""

    activation: np.ndarray  # (2, 5) |tau| / MVC of the last tick
    m_active: np.ndarray  # (2, 5) three-compartment fractions
    m_fatigued: np.ndarray  # (2, 5)
    m_resting: np.ndarray  # (2, 5)
    effort_integral_s: float  # integrated activation (s)
    peak_fatigue: float  # largest capacity lost so far (fraction)


def initial_leg_state() -> np.ndarray:
    """Rested legs: a one-element :class:`LegState` record array."""
    z = np.zeros
    return as_record(LegState(z((2, 5)), z((2, 5)), z((2, 5)), np.ones((2, 5)), 0.0, 0.0))


@jit
def legs(c: LegConstants, s: LegState, xi: np.ndarray, xi_dot: np.ndarray,
         xi_eq: np.ndarray, noise: np.ndarray, foot_out: np.ndarray) -> None:
    """Foot forces and torques ``foot_out`` (2, 5) on the platforms felt at ``xi``, ``xi_dot``
    (2, 5), around the equilibrium command ``xi_eq`` (2, 5); ``noise`` (2, 2, 5) standard
    normals (multiplicative, floor). Updates activation, fatigue and the workload sums."""
    yaw = c.yaw_range_rad
    # the fields used, read once
    k0, k_cap, d_time, mvc, floor = (c.stiffness_0, c.stiffness_cap, c.damping_time_s, c.mvc,
                                     c.noise_floor)
    f_rate, r_rate = c.fatigue_rate_per_s, c.recovery_rate_per_s
    rates = FatigueRates(c.fatigue_recruitment_per_s, c.fatigue_relaxation_per_s,
                         c.fatigue_rest_recovery_factor)
    act, m_a, m_f, m_r = s.activation, s.m_active, s.m_fatigued, s.m_resting
    gain, noise_k = c.stiffness_gain_at_mvc, c.motor_noise_k
    beyond, damping_cap = c.yaw_command_beyond_rad, c.ankle_damping_cap
    stiffening_scale, stiffening_nm = c.yaw_stiffening_scale_rad, c.yaw_stiffening_nm
    for i in range(2):
        # the foot's own range: internal rotation is small (left foot: negative yaw)
        internal, external = yaw, 2.0 * yaw
        lo, hi = (-external, internal) if i == RIGHT else (-internal, external)
        for r in range(5):
            eq = xi_eq[i, r]
            if r == 4:  # the command may aim past the range (pushing at the end stop)
                eq = min(max(eq, lo - beyond), hi + beyond)
            k = k0[r] * (1.0 + gain * act[i, r])
            k = min(k, k_cap[r])
            d = d_time[r] * k
            if r >= 2:
                d = min(d, damping_cap)
            foot_out[i, r] = k * (eq - xi[i, r]) - d * xi_dot[i, r]
        x4 = xi[i, 4]
        over = abs(x4) - (internal if (x4 > 0) == (i == RIGHT) else external)
        if over > 0:  # passive stiffening beyond the anatomical range
            foot_out[i, 4] -= math.copysign(
                stiffening_nm * (math.exp(over / stiffening_scale) - 1.0), x4)
        for r in range(5):
            cap = mvc[r] * (m_a[i, r] + m_r[i, r])
            tau = min(max(foot_out[i, r], -cap), cap)
            tau = signal_dependent_noise(tau, noise_k, noise[i, 0, r], floor[r], noise[i, 1, r])
            act[i, r] = min(abs(tau) / mvc[r], 1.0)
            foot_out[i, r] = tau
    min_capacity = 1e300
    for i in range(2):
        for r in range(5):
            ma, mf, mr = fatigue_step(m_a[i, r], m_f[i, r], m_r[i, r], act[i, r], f_rate[i, r],
                                      r_rate[i, r], rates, c.dt_s)
            m_a[i, r], m_f[i, r], m_r[i, r] = ma, mf, mr
            min_capacity = min(min_capacity, ma + mr)
    total = 0.0
    for i in range(2):
        for r in range(5):
            total += act[i, r]
    s.effort_integral_s += total * c.dt_s
    s.peak_fatigue = max(s.peak_fatigue, 1.0 - min_capacity)
