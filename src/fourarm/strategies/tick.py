"""One control tick of a shared-control strategy, written once: the same function runs
compiled in the closed loop (``fourarm.sim.loop``) and behind the hardware-facing
:meth:`fourarm.strategies.SharedControl.step`, and as plain Python under
``NUMBA_DISABLE_JIT=1``.

The stages, each in its module: what the tick trusts and when the robots stop (``safety``:
a sample that is not a measurement holds; a run of them, or motion beyond a limit, latches a
safe stop), grasp detection (eq. 12, ``grasp``), the mode machine
(Figure 4, ``modes``), the desired dynamics of individual control (eqs. 7-13, 23,
``individual``) or coordinated control (eqs. 14-25, ``coordinated``), the arm command (eqs. 3-4,
``arm``) and the haptic rendering (eqs. 6, 9, 13, 22-25, ``haptics``).
"""

from __future__ import annotations

import math

import numpy as np

from fourarm.control.spatial import copy1, palm_normal
from fourarm.jit import jit
from fourarm.strategies import (
    arm,
    coordinated,
    grasp,
    haptics,
    individual,
    modes,
    passivity,
    safety,
)
from fourarm.strategies.state import (
    COORDINATED,
    FETCHING,
    RELEASED,
    Sensed,
    StrategyConstants,
    StrategyState,
    TickOutput,
)


@jit
def tick_records(k: np.ndarray, s: np.ndarray, x: np.ndarray, dt_s: float,
                 out: np.ndarray) -> None:
    """:func:`tick` on one-element record arrays (the cheap way to pass records from
    Python)."""
    tick(k[0], s[0], x[0], dt_s, out[0])


@jit
def hold_records(k: np.ndarray, x: np.ndarray, out: np.ndarray,
                 free_platforms: bool = False) -> None:
    """:func:`fourarm.strategies.arm.hold` on one-element record arrays."""
    arm.hold(k[0], x[0], out[0], free_platforms)


@jit
def reset_records(s: np.ndarray) -> None:
    """:func:`fourarm.strategies.safety.reset` on a one-element state record array."""
    safety.reset(s[0])


@jit
def trip_records(s: np.ndarray, reason: int, t_s: float) -> None:
    """:func:`fourarm.strategies.safety.trip` on a one-element state record array."""
    safety.trip(s[0], reason, t_s)


@jit
def tick(k: StrategyConstants, s: StrategyState, x: Sensed, dt_s: float,
         out: TickOutput) -> None:
    """One tick: updates the state ``s`` in place and writes ``out``.

    During a latched safe stop it only stops (arms damped, platforms free). On an unusable
    sample (:func:`fourarm.strategies.safety.check_inputs`) it holds and keeps the strategy's
    memory, counting the run; ``invalid_ticks_to_stop`` in a row, or measured motion beyond a
    limit (:func:`~fourarm.strategies.safety.check_motion`), latch the safe stop. The reason
    is ``out.hold_reason``."""
    if s.fault_reason != safety.OK:
        arm.hold(k, x, out, True)
        out.hold_reason = s.fault_reason
        out.faulted = True
        return
    reason = safety.check_inputs(k, s, x, dt_s)
    if reason != safety.OK:
        s.invalid_streak += 1
        if s.invalid_streak >= k.invalid_ticks_to_stop:
            safety.latch(s, safety.INVALID_RUN, reason, x.t_s)
        arm.hold(k, x, out, s.fault_reason != safety.OK)
        out.hold_reason = reason
        out.faulted = s.fault_reason != safety.OK
        return
    s.invalid_streak = 0
    safety.accept_sample(s, x)
    fault = safety.check_motion(k, s, x)
    if fault != safety.OK:
        safety.latch(s, fault, fault, x.t_s)
        arm.hold(k, x, out, True)
        out.hold_reason = fault
        out.faulted = True
        return
    out.input_valid = True
    out.hold_reason = safety.OK
    out.faulted = False
    quat, force, xi, pos = x.palm_quat_wxyz, x.palm_force_n, x.xi, x.palm_position_m
    f_meas, f_mean = out.force_normal_meas_n, out.force_window_mean_n
    palm_normals = np.empty((2, 3))
    for i in range(2):  # eq. 12 on the measured normal forces
        copy1(palm_normals[i], palm_normal(quat[i]))
        f_meas[i] = grasp.normal_force(force[i], palm_normals[i])
    grasp.push_window(s, f_meas, f_mean)
    grasped = grasp.is_grasped(f_mean, k.grasp_threshold_n)
    out.grasped = grasped
    attractors = np.empty((2, 3))
    omega_h = np.empty(2)
    for i in range(2):  # eq. 8 for both feet
        omega_h[i] = individual.foot_attractor(k, xi[i], attractors[i])
    distance = np.empty(3)
    for r in range(3):
        distance[r] = pos[1, r] - pos[0, r]  # x^D, eq. 14
    distance_norm = math.sqrt(distance[0] ** 2 + distance[1] ** 2 + distance[2] ** 2)
    if k.coordination:
        modes.transition(k, s, x, grasped, distance, distance_norm, attractors)
    v_d = np.zeros((2, 3))
    w_h = np.zeros((2, 3))
    squeeze = 0.0
    mode = s.mode
    if mode == COORDINATED or mode == RELEASED:
        speed_limit = k.speed_limit_coordinated_m_s
        squeeze = coordinated.coordinated(k, s, x, grasped, distance, v_d, w_h, out)
    elif mode == FETCHING:
        speed_limit = k.speed_limit_individual_m_s
        individual.fetching(k, s, x, attractors, omega_h, palm_normals, v_d, w_h, out)
    else:
        speed_limit = k.speed_limit_individual_m_s
        individual.individual(k, x, grasped, attractors, omega_h, palm_normals, distance,
                              v_d, w_h, out)
    for i in range(2):
        arm.arm_command(k, s, x, i, v_d[i], w_h[i], speed_limit, dt_s, out)  # eqs. 3-4
    haptics.platform_command(k, x, out)
    if k.energy_tanks:  # the passivity layer under the strategy (the robots' two tanks)
        passivity.robot_side(k, s, x, dt_s, out)
    out.squeeze_rate_m_s = squeeze
    out.distance_norm_m = distance_norm
    out.release_distance_m = (modes.release_distance(k, s) if s.has_grasped_once
                              else np.nan)
