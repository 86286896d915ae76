"""The paper's objective metrics (§3.2), as pure functions.

- sigma_k = (t_max - t_k) / t_max (eq. 26), t_k the *duration* of sub-task k; a sub-task not
  done counts t_k = t_max, i.e. sigma_k = 0 (reading 14).
- s = number of sub-tasks done; N_f = number of falls.
- beta_T = (sum_k^s sigma_k) / (s_max exp(N_f / s_max)) (eq. 27); equal to eq. 28,
  (s - t_total / t_max) / (s_max exp(N_f / s_max)), with t_total the sum of the finished
  sub-tasks' durations.
- Force mean and standard deviation of each arm's measured normal force while grasped.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

S_MAX = 8
T_MAX_S = 300.0


def efficiencies(durations_s: Sequence[float | None], t_max_s: float = T_MAX_S) -> list[float]:
    """Eq. 26 for each of the sub-tasks; None (not done) gives 0."""
    out = []
    for t in durations_s:
        tk = t_max_s if t is None else min(max(float(t), 0.0), t_max_s)
        out.append((t_max_s - tk) / t_max_s)
    return out


def success(durations_s: Sequence[float | None], falls: int, t_max_s: float = T_MAX_S,
            s_max: int = S_MAX) -> float:
    """Eq. 27: beta_T."""
    sig = efficiencies(durations_s, t_max_s)
    done = [s for s, t in zip(sig, durations_s, strict=True) if t is not None]
    return sum(done) / (s_max * math.exp(falls / s_max))


def success_eq28(subtasks_done: int, t_total_s: float, falls: int, t_max_s: float = T_MAX_S,
                 s_max: int = S_MAX) -> float:
    """Eq. 28: (s - t_total / t_max) / (s_max exp(N_f / s_max))."""
    return (subtasks_done - t_total_s / t_max_s) / (s_max * math.exp(falls / s_max))


def grasp_force_stats(force_n: np.ndarray, grasped: np.ndarray) -> tuple[float | None,
                                                                          float | None]:
    """(mean, std) of a measured normal force over the grasped ticks; (None, None) if none."""
    f = np.asarray(force_n, dtype=float)[np.asarray(grasped, dtype=bool)]
    if f.size == 0:
        return None, None
    return float(f.mean()), float(f.std())


def trial_metrics(durations_s: Sequence[float | None], falls: int, log: dict,
                  t_max_s: float = T_MAX_S) -> dict:
    """The metrics.json fields computable from sub-task durations, falls and the log."""
    s = sum(t is not None for t in durations_s)
    fm, fs = {}, {}
    for side in ("left", "right"):
        fm[side], fs[side] = grasp_force_stats(log[f"force_meas_{side}_n"], log["grasped"])
    return {
        "subtasks_completed": s,
        "subtask_times_s": [None if t is None else float(t) for t in durations_s],
        "efficiency": efficiencies(durations_s, t_max_s),
        "falls": int(falls),
        "total_time_s": float(sum(t for t in durations_s if t is not None)),
        "success": success(durations_s, falls, t_max_s),
        "force_mean_n": fm,
        "force_std_n": fs,
    }


def control_energy(log: dict, dt_s: float) -> dict:
    """Energy (J) the controllers delivered through their ports over the trial (``*_out_j``)
    and took in (``*_in_j``), robots (F_R,c . v + T_R,c . omega) and platforms
    (tau_M,c . xi_dot), from the logged commands and measured velocities."""
    out = {}
    for port in ("robots", "platforms"):
        total = 0.0
        p = 0.0
        for s in ("left", "right"):
            if port == "robots":
                p = sum(np.asarray(log[f"{q}_{s}_{a}"], dtype=float)
                        * np.asarray(log[f"{v}_{s}_{a}"], dtype=float)
                        for q, v in (("fc", "v"), ("tc", "w")) for a in "xyz")
            else:
                p = sum(np.asarray(log[f"tau_m_{s}_{k}"], dtype=float)
                        * np.asarray(log[f"xid_{s}_{k}"], dtype=float) for k in range(1, 6))
            total = total + p
        out[f"{port}_out_j"] = float(np.clip(total, 0, None).sum() * dt_s)
        out[f"{port}_in_j"] = float(np.clip(-total, 0, None).sum() * dt_s)
    return out
