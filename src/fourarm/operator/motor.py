"""Human motor-control building blocks for the virtual participant (reference-data §5).

Each is a small model with its source:

- minimum-jerk point-to-point motion (Flash & Hogan 1985): x(tau) = x0 + (xf - x0)
  (10 tau^3 - 15 tau^4 + 6 tau^5), tau = t / T; peak speed 1.875 D / T.
- Fitts' law, Shannon form (MacKenzie 1992): MT = a + b log2(A / W + 1).
- signal-dependent motor noise (Harris & Wolpert 1998): u' = u (1 + k xi), xi ~ N(0, 1).
- pure transport delays (visual 100-150 ms, proprioceptive ~60 ms; Cross et al. 2019).
- three-compartment fatigue (Xia & Frey Law 2008; Frey-Law, Looft & Heitsman 2012): active,
  fatigued and resting fractions of a muscle group's motor units.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np


def minimum_jerk(x0, xf, t_s: float, duration_s: float):
    """Position of a minimum-jerk move from x0 to xf at time t (clamped to [0, duration])."""
    if duration_s <= 0:
        return np.asarray(xf, dtype=float)
    tau = min(max(t_s / duration_s, 0.0), 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau * tau)
    return np.asarray(x0, dtype=float) + (np.asarray(xf, dtype=float) - x0) * s


def minimum_jerk_peak_speed(distance: float, duration_s: float) -> float:
    """1.875 D / T: the analytic peak speed of a minimum-jerk move."""
    return 1.875 * distance / duration_s


def fitts_time(amplitude: float, width: float, a_s: float, b_s_per_bit: float) -> float:
    """MT = a + b log2(A / W + 1) (s)."""
    return a_s + b_s_per_bit * math.log2(abs(amplitude) / width + 1.0)


def signal_dependent_noise(u: np.ndarray, k: float, xi: np.ndarray,
                           floor: np.ndarray | float = 0.0,
                           xi_floor: np.ndarray | None = None) -> np.ndarray:
    """u (1 + k xi) plus a small constant-variance floor ``floor * xi_floor`` (N, N·m);
    ``xi``, ``xi_floor`` are standard normal draws of u's shape (drawn by the caller, so that
    a compiled copy can use the same stream)."""
    u = np.asarray(u, dtype=float)
    out = u * (1.0 + k * xi)
    return out if xi_floor is None else out + floor * xi_floor


class DelayLine:
    """A pure delay of ``delay_s`` on a signal sampled every ``dt_s`` (first value until full)."""

    def __init__(self, delay_s: float, dt_s: float):
        self.n = max(0, int(round(delay_s / dt_s)))
        self.buffer: deque = deque(maxlen=self.n + 1)

    def push(self, value):
        self.buffer.append(value)
        return self.buffer[0]


@dataclass
class ThreeCompartmentFatigue:
    """M_A (active), M_F (fatigued), M_R (resting), fractions of the maximal capacity.

    dM_A/dt = C - F M_A, dM_F/dt = F M_A - R_eff M_F, dM_R/dt = -C + R_eff M_F, with the
    controller C of Xia & Frey Law (2008): C = L_D (TL - M_A) while recruiting (limited by
    M_R), C = L_R (TL - M_A) while relaxing; R_eff = r R at rest (Looft et al. 2018).
    ``capacity`` = M_A + M_R, the fraction of the maximal force still available.
    """

    fatigue_rate_per_s: float
    recovery_rate_per_s: float
    l_d: float = 10.0
    l_r: float = 10.0
    rest_recovery_factor: float = 15.0
    m_a: float = 0.0
    m_f: float = 0.0
    m_r: float = 1.0

    @property
    def capacity(self) -> float:
        return self.m_a + self.m_r

    def step(self, target_load, dt_s: float) -> None:
        """Advance by dt with the demanded load TL (fraction of the maximal force)."""
        tl = min(max(target_load, 0.0), 1.0)
        if self.m_a < tl:
            c = self.l_d * (tl - self.m_a)
            c = min(c, self.l_d * self.m_r)
        else:
            c = self.l_r * (tl - self.m_a)
        r = self.recovery_rate_per_s * (self.rest_recovery_factor if tl <= 1e-3 else 1.0)
        f = self.fatigue_rate_per_s
        da = c - f * self.m_a
        df = f * self.m_a - r * self.m_f
        dr = -c + r * self.m_f
        self.m_a = min(max(self.m_a + dt_s * da, 0.0), 1.0)
        self.m_f = min(max(self.m_f + dt_s * df, 0.0), 1.0)
        self.m_r = min(max(self.m_r + dt_s * dr, 0.0), 1.0)
        total = self.m_a + self.m_f + self.m_r
        if total > 0:
            self.m_a, self.m_f, self.m_r = self.m_a / total, self.m_f / total, self.m_r / total


class FatigueBank:
    """The same three-compartment model for several muscle groups at once (numpy arrays)."""

    def __init__(self, fatigue_rates_per_s, recovery_rates_per_s, l_d: float = 10.0,
                 l_r: float = 10.0, rest_recovery_factor: float = 15.0):
        self.f = np.asarray(fatigue_rates_per_s, dtype=float)
        self.r = np.asarray(recovery_rates_per_s, dtype=float)
        self.l_d, self.l_r, self.rest = l_d, l_r, rest_recovery_factor
        self.m_a = np.zeros_like(self.f)
        self.m_f = np.zeros_like(self.f)
        self.m_r = np.ones_like(self.f)

    @property
    def capacity(self) -> np.ndarray:
        return self.m_a + self.m_r

    def step(self, target_load: np.ndarray, dt_s: float) -> None:
        """Element-wise :meth:`ThreeCompartmentFatigue.step`."""
        tl = np.clip(target_load, 0.0, 1.0)
        recruit = self.m_a < tl
        c = np.where(recruit, np.minimum(self.l_d * (tl - self.m_a), self.l_d * self.m_r),
                     self.l_r * (tl - self.m_a))
        r = self.r * np.where(tl <= 1e-3, self.rest, 1.0)
        da = c - self.f * self.m_a
        df = self.f * self.m_a - r * self.m_f
        dr = -c + r * self.m_f
        self.m_a = np.clip(self.m_a + dt_s * da, 0.0, 1.0)
        self.m_f = np.clip(self.m_f + dt_s * df, 0.0, 1.0)
        self.m_r = np.clip(self.m_r + dt_s * dr, 0.0, 1.0)
        total = self.m_a + self.m_f + self.m_r
        self.m_a, self.m_f, self.m_r = self.m_a / total, self.m_f / total, self.m_r / total
