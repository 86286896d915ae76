"""What a strategy tick trusts, and when the robots stop (ours: the paper has no safety
layer; ``SafetyParams`` holds every bound with its source).

Two levels, as libfranka's reflexes:

- **hold**: a sample that is not a measurement (non-finite, a non-unit quaternion, a time
  stamp that is stale, goes backwards or lies in the future, a reading beyond a physical
  bound, a palm outside the workspace box) is not used; the tick holds (arms damped, no desired
  motion) and the strategy's memory is kept. ``check_inputs`` says why.
- **safe stop** (latched): ``invalid_ticks_to_stop`` unusable samples in a row, or measured
  motion beyond a limit (``check_motion``: a palm faster than ``palm_speed_fault_m_s`` or
  chattering for ``palm_speed_fault_ticks``, a joint near its position or velocity limit),
  or a stop from outside (a missed-deadline run, an operator's button: :func:`trip`). The
  arms hold with damping, the platforms are freed (no torque), until :func:`reset`.

Every reason is a small integer (``REASONS`` names them) so that the compiled tick can log it.
"""

from __future__ import annotations

import math

import numpy as np

from fourarm.jit import jit
from fourarm.strategies.state import Sensed, StrategyConstants, StrategyState

OK = 0
# the tick holds on this sample
NON_FINITE = 1
NON_UNIT_QUATERNION = 2
BAD_PERIOD = 3
STALE_SAMPLE = 4
TIME_BACKWARDS = 5
TIME_IN_FUTURE = 6
PALM_SPEED_BOUND = 7
PALM_ANGVEL_BOUND = 8
FORCE_RANGE = 9
OUTSIDE_WORKSPACE = 10
PLATFORM_RANGE = 11
PLATFORM_SPEED_BOUND = 12
# latched safe stops
INVALID_RUN = 13
PALM_OVERSPEED = 14
JOINT_POSITION_LIMIT = 15
JOINT_SPEED_LIMIT = 16
DEADLINE_MISSES = 17
EXTERNAL_STOP = 18
PALM_CHATTER = 19

REASONS = (
    "", "non-finite reading", "non-unit palm quaternion", "control period not > 0",
    "stale sample", "time stamp went backwards", "time stamp in the future",
    "palm speed beyond the sensor bound", "palm angular speed beyond the sensor bound",
    "force beyond the F/T sensor range", "palm outside the workspace box",
    "platform reading beyond its range", "platform speed beyond the sensor bound",
    "unusable samples in a row", "palm speed over its limit", "joint near its position limit",
    "joint near its velocity limit", "control deadlines missed in a row", "stopped from outside",
    "palm velocity chattering",
)
FIRST_STOP = INVALID_RUN  # codes >= this are latched safe stops


def reason_name(code: int) -> str:
    """The reason's text ('' for OK); an unknown code says so."""
    return REASONS[code] if 0 <= code < len(REASONS) else f"unknown reason {code}"



def fault_text(s) -> str:
    """Why the strategy state ``s`` is in a safe stop ('' while it is not), with the last
    sample's reason for a run of unusable samples."""
    code, detail = int(s.fault_reason), int(s.fault_detail)
    if code == 0:
        return ""
    if code == INVALID_RUN:
        return f"{reason_name(code)} ({reason_name(detail)})"
    return reason_name(code)

@jit
def _norm3(v: np.ndarray) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


@jit
def check_inputs(k: StrategyConstants, s: StrategyState, x: Sensed, dt_s: float) -> int:
    """OK when the sample of this tick can be used, else the first reason it cannot (in the
    order: period, finiteness, quaternions, time stamps, physical bounds). Reads ``s`` (the
    last accepted time stamps), changes nothing."""
    if not (dt_s > 0.0) or not math.isfinite(dt_s):
        return BAD_PERIOD
    pos, vel, angvel, force = (x.palm_position_m, x.palm_velocity_m_s, x.palm_angvel_rad_s,
                               x.palm_force_n)
    quat, xi, xi_dot, stamps = x.palm_quat_wxyz, x.xi, x.xi_dot, x.sample_t_s
    acc = x.t_s
    for j in range(4):  # a stamp may be -inf (never sampled: stale), not NaN or +inf
        if math.isnan(stamps[j]) or stamps[j] == math.inf:
            return NON_FINITE
    for i in range(2):
        for r in range(3):
            acc += pos[i, r] + vel[i, r] + angvel[i, r] + force[i, r]
        for r in range(4):
            acc += quat[i, r]
        for r in range(5):
            acc += xi[i, r] + xi_dot[i, r]
        if x.joints_known:
            for r in range(7):
                acc += x.joint_position_rad[i, r] + x.joint_velocity_rad_s[i, r]
    if not math.isfinite(acc):  # one sum: any NaN or inf (or overflow) makes it non-finite
        return NON_FINITE
    for i in range(2):
        n2 = quat[i, 0] ** 2 + quat[i, 1] ** 2 + quat[i, 2] ** 2 + quat[i, 3] ** 2
        if abs(n2 - 1.0) > k.quat_norm_tolerance:
            return NON_UNIT_QUATERNION
    t = x.t_s
    if t < s.last_t_s:
        return TIME_BACKWARDS
    for j in range(4):
        if stamps[j] > t + k.future_tolerance_s:
            return TIME_IN_FUTURE
        if stamps[j] < s.last_sample_t_s[j]:
            return TIME_BACKWARDS
        allowed = k.sensor_max_age_s + (k.network_delay_s if j >= 2 else 0.0)
        if t - stamps[j] > allowed:
            return STALE_SAMPLE
    lo, hi = k.workspace_min_m, k.workspace_max_m
    for i in range(2):
        if _norm3(vel[i]) > k.palm_speed_bound_m_s:
            return PALM_SPEED_BOUND
        if _norm3(angvel[i]) > k.palm_angvel_bound_rad_s:
            return PALM_ANGVEL_BOUND
        if _norm3(force[i]) > k.force_sensor_range_n:
            return FORCE_RANGE
        for r in range(3):
            if pos[i, r] < lo[r] or pos[i, r] > hi[r]:
                return OUTSIDE_WORKSPACE
        for r in range(5):
            if abs(xi[i, r]) > k.platform_range[r]:
                return PLATFORM_RANGE
            if abs(xi_dot[i, r]) > k.platform_speed_bound[r]:
                return PLATFORM_SPEED_BOUND
    return OK


@jit
def accept_sample(s: StrategyState, x: Sensed) -> None:
    """Remember the time stamps of a sample the tick used (for the next one's checks)."""
    s.last_t_s = x.t_s
    for j in range(4):
        s.last_sample_t_s[j] = x.sample_t_s[j]


@jit
def check_motion(k: StrategyConstants, s: StrategyState, x: Sensed) -> int:
    """OK, or the limit that the measured motion of a usable sample breaks: a palm over
    ``palm_speed_fault_m_s``, or chattering (its velocity changing by more than
    ``palm_chatter_m_s`` per tick, each change against the last: the signature of a sampled
    loop beyond its stability bound), for ``palm_speed_fault_ticks`` ticks in a row (counted
    in ``s``); a joint within the margin of its position limit or over its speed fraction."""
    vel = x.palm_velocity_m_s
    over, chatter = s.palm_over_ticks, s.palm_chatter_ticks
    last, change = s.palm_last_velocity_m_s, s.palm_last_change_m_s
    code = OK
    for i in range(2):
        if _norm3(vel[i]) > k.palm_speed_fault_m_s:
            over[i] += 1
        else:
            over[i] = 0
        d = np.empty(3)
        for r in range(3):
            d[r] = vel[i, r] - last[i, r]  # NaN at the first sample: no chatter
        against = d[0] * change[i, 0] + d[1] * change[i, 1] + d[2] * change[i, 2] < 0.0
        if against and _norm3(d) > k.palm_chatter_m_s:
            chatter[i] += 1
        else:
            chatter[i] = 0
        for r in range(3):
            last[i, r] = vel[i, r]
            change[i, r] = d[r] if np.isfinite(d[r]) else 0.0
        if over[i] >= k.palm_speed_fault_ticks:
            code = PALM_OVERSPEED
        elif chatter[i] >= k.palm_speed_fault_ticks and code == OK:
            code = PALM_CHATTER
    if code != OK:
        return code
    if x.joints_known:
        q, qd = x.joint_position_rad, x.joint_velocity_rad_s
        for i in range(2):
            for r in range(7):
                if abs(q[i, r]) > k.joint_position_stop_rad[r]:
                    return JOINT_POSITION_LIMIT
                if abs(qd[i, r]) > k.joint_speed_stop_rad_s[r]:
                    return JOINT_SPEED_LIMIT
    return OK


@jit
def latch(s: StrategyState, reason: int, detail: int, t_s: float) -> None:
    """Latch a safe stop: ``reason`` (a stop code), ``detail`` (for INVALID_RUN the last
    sample's reason, else the same code), when."""
    if s.fault_reason == OK:
        s.fault_reason = reason
        s.fault_detail = detail
        s.fault_t_s = t_s


@jit
def trip(s: StrategyState, reason: int, t_s: float) -> None:
    """A safe stop from outside the tick (missed deadlines, a stop button): latched as
    :func:`latch`."""
    latch(s, reason, reason, t_s)


@jit
def reset(s: StrategyState) -> None:
    """The explicit reset a latched safe stop needs: clears the stop and the counters (the
    strategy resumes from its memory at the next usable sample)."""
    s.fault_reason = OK
    s.fault_detail = OK
    s.fault_t_s = np.nan
    s.invalid_streak = 0
    for i in range(2):
        s.palm_over_ticks[i] = 0
        s.palm_chatter_ticks[i] = 0
