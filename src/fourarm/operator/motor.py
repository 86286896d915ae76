"""Human motor-control building blocks for the virtual participant (reference-data §5).

Each is a small model with its source:

- minimum-jerk point-to-point motion (Flash & Hogan 1985): x(tau) = x0 + (xf - x0)
  (10 tau^3 - 15 tau^4 + 6 tau^5), tau = t / T; peak speed 1.875 D / T.
- Fitts' law, Shannon form (MacKenzie 1992): MT = a + b log2(A / W + 1).
- signal-dependent motor noise (Harris & Wolpert 1998): u' = u (1 + k xi), xi ~ N(0, 1).
- pure transport delays (visual 100-150 ms, proprioceptive ~60 ms; Cross et al. 2019): rings
  in the planner (``fourarm.operator.planner``).
- three-compartment fatigue (Xia & Frey Law 2008; Frey-Law, Looft & Heitsman 2012): active,
  fatigued and resting fractions of a muscle group's motor units.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fourarm.jit import jit


@jit
def minimum_jerk_fraction(t_s: float, duration_s: float) -> float:
    """s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, tau = t / T clamped to [0, 1]: a minimum-jerk
    move from x0 to xf is at x0 + (xf - x0) s (the planner's moves)."""
    tau = min(max(t_s / duration_s, 0.0), 1.0)
    return math.pow(tau, 3.0) * (10 - 15 * tau + 6 * tau * tau)


def minimum_jerk(x0, xf, t_s: float, duration_s: float):
    """Position of a minimum-jerk move from x0 to xf at time t (clamped to [0, duration])."""
    if duration_s <= 0:
        return np.asarray(xf, dtype=float)
    s = minimum_jerk_fraction(t_s, duration_s)
    return np.asarray(x0, dtype=float) + (np.asarray(xf, dtype=float) - x0) * s


def minimum_jerk_peak_speed(distance: float, duration_s: float) -> float:
    """1.875 D / T: the analytic peak speed of a minimum-jerk move."""
    return 1.875 * distance / duration_s


@jit
def fitts_time(amplitude: float, width: float, a_s: float, b_s_per_bit: float) -> float:
    """MT = a + b log2(A / W + 1) (s)."""
    return a_s + b_s_per_bit * math.log2(abs(amplitude) / width + 1.0)


@jit
def signal_dependent_noise(u: float, k: float, xi: float, floor: float,
                           xi_floor: float) -> float:
    """u (1 + k xi) plus a small constant-variance floor ``floor * xi_floor`` (N, N·m);
    ``xi``, ``xi_floor`` are standard normal draws (drawn by the caller from the
    participant's stream). Works element-wise on arrays too."""
    return u * (1.0 + k * xi) + floor * xi_floor


class FatigueRates(NamedTuple):
    """The controller gains of the three-compartment model (Xia & Frey Law 2008; Looft et al.
    2018): recruitment L_D and relaxation L_R (1/s), and the factor r on recovery at rest."""

    l_d: float = 10.0
    l_r: float = 10.0
    rest_recovery_factor: float = 15.0


@jit
def fatigue_step(m_a: float, m_f: float, m_r: float, target_load: float, f: float, r: float,
                 rates: FatigueRates, dt_s: float) -> tuple[float, float, float]:
    """One step of the three-compartment model (Xia & Frey Law 2008) for one muscle group:
    returns (M_A, M_F, M_R), fractions of the maximal capacity, after ``dt_s`` with the
    demanded load TL (fraction of the maximal force). ``f``, ``r``: fatigue and recovery
    rates (1/s) of the group.

    dM_A/dt = C - F M_A, dM_F/dt = F M_A - R_eff M_F, dM_R/dt = -C + R_eff M_F, with the
    controller C = L_D (TL - M_A) while recruiting (limited by L_D M_R), C = L_R (TL - M_A)
    while relaxing; R_eff = r R at rest (Looft et al. 2018). Explicit Euler, each compartment
    clipped to [0, 1], then renormalised to sum 1.
    """
    tl = min(max(target_load, 0.0), 1.0)
    if m_a < tl:
        c = min(rates.l_d * (tl - m_a), rates.l_d * m_r)
    else:
        c = rates.l_r * (tl - m_a)
    rr = r * (rates.rest_recovery_factor if tl <= 1e-3 else 1.0)
    da = c - f * m_a
    df = f * m_a - rr * m_f
    dr = -c + rr * m_f
    m_a = min(max(m_a + dt_s * da, 0.0), 1.0)
    m_f = min(max(m_f + dt_s * df, 0.0), 1.0)
    m_r = min(max(m_r + dt_s * dr, 0.0), 1.0)
    tot = m_a + m_f + m_r
    return m_a / tot, m_f / tot, m_r / tot


class ThreeCompartmentFatigue:
    """One muscle group's fatigue state (:func:`fatigue_step`); ``capacity`` = M_A + M_R,
    the fraction of the maximal force still available."""

    def __init__(self, fatigue_rate_per_s: float, recovery_rate_per_s: float,
                 rates: FatigueRates | None = None):
        self.fatigue_rate_per_s = fatigue_rate_per_s
        self.recovery_rate_per_s = recovery_rate_per_s
        self.rates = rates or FatigueRates()
        self.m_a, self.m_f, self.m_r = 0.0, 0.0, 1.0

    @property
    def capacity(self) -> float:
        return self.m_a + self.m_r

    def step(self, target_load, dt_s: float) -> None:
        """Advance by dt with the demanded load TL (fraction of the maximal force)."""
        self.m_a, self.m_f, self.m_r = fatigue_step(
            self.m_a, self.m_f, self.m_r, float(target_load), self.fatigue_rate_per_s,
            self.recovery_rate_per_s, self.rates, dt_s)
