"""The virtual participant's planning layer compiled (numba), for ``fourarm.sim.fastloop``.

:meth:`fourarm.operator.participant.VirtualParticipant.plan` is the readable specification:
senses (delayed, noisy vision; delayed proprioception), the task plan over the sub-tasks,
the neural equilibrium command ``xi_eq`` of both feet and the hands' wrench. This module
computes the same update on flat arrays, so that a whole chunk of a trial (planning layer,
legs, strategy, ports and physics) runs without returning to Python. The same random streams
are used (numba draws from the participant's own ``numpy.random.Generator`` objects, bit for
bit), so a trial is the same with either planner: ``tests/test_fastplan.py`` compares a whole
U+F trial and 45 s of U, C and C+F with the Python planner.

State lives in a :class:`PlanState` (a named tuple of arrays) made from a participant by
:func:`pack` at any point of its life; :func:`unpack` writes the participant's visible state
(task step, counts, squeeze, equilibrium command, hands) back after a compiled run.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fourarm.jit import inline, jit
from fourarm.params.geometry import SCREW_ANGLES_DEG
from fourarm.percept import MODE_NAMES, P_MODE, P_PALMS, P_T, P_XI

# step kinds and goals (the participant's ``steps`` list as integer pairs)
KINDS = ("grasp", "carry", "screws", "release", "weigh", "rest")
ARGS = (None, "start", "here", "front", "scale_above", "scale", "final_above", "final")
K_GRASP, K_CARRY, K_SCREWS, K_RELEASE, K_WEIGH, K_REST = range(6)
A_NONE, A_START, A_HERE, A_FRONT, A_SCALE_ABOVE, A_SCALE, A_FINAL_ABOVE, A_FINAL = range(8)
M_INDIVIDUAL, M_COORDINATED, M_RELEASED, M_FETCHING = (
    MODE_NAMES.index(m) for m in ("individual", "coordinated", "released", "fetching"))
STAGES = ("approach", "touch", "squeeze")
S_APPROACH, S_TOUCH, S_SQUEEZE = range(3)



def _offsets(*sizes: int) -> tuple[int, ...]:
    """Start offsets of consecutive fields of these sizes, then the total size."""
    starts = [sum(sizes[:k]) for k in range(len(sizes))]
    return (*starts, sum(sizes))


# constants (``c``), sizes in the second tuple
(C_DT, C_H, C_FRONT, C_SCALE_XY, C_FINAL_XY, C_TABLE_Z, C_SCALE_TOP, C_XO, C_REST, C_MIN_Z,
 C_YU10, C_YU01, C_YU22, C_YU33, C_YC01, C_YC10, C_YC22, C_YC34, C_ROLL_DZ, C_YAW_DZ,
 C_YAW_LIM, C_SKILL, C_FITTS_A, C_FITTS_B, C_REACTION, C_PERSIST, C_SCREW_LO, C_SCREW_HI,
 C_SCREW_TORQUE, C_SCREW_PUSH, C_SQUEEZE_RATE, C_VIS_A, C_VIS_C, C_CLIM, C_COORD, C_J,
 C_DOM, C_SLIP_A, N_C) = _offsets(1, 3, 3, 2, 2, 1, 1, 3, 6, 1,
                                  1, 1, 1, 1, 1, 1, 1, 1, 1, 1,
                                  1, 1, 1, 1, 1, 1, 1, 1,
                                  1, 1, 1, 1, 1, 3, 1, 1,
                                  1, 1)
# integer state (``iv``)
(I_STEP, I_NSTEPS, I_DONE, I_SCREW_K, I_SCREWS_DONE, I_MODE_SWITCHES, I_LAST_MODE, I_STAGE,
 I_OBJ_PLAN, I_PALM_PLAN, I_CENTER, I_ND_ANCHOR, I_FINAL_GOAL, I_T_SWITCH, I_SLIP_SET,
 I_EYE_N, I_PRO_N, I_LAG_N, I_SLIP_N, I_TICK, N_I) = range(21)
# float state (``fv``)
(V_STEP_T0, V_WAIT, V_SQUEEZE, V_SQ_YAW, V_SLIP_REL, V_SLIP_RATE, V_STABLE, V_CONTACT,
 V_SCREW_LEFT, V_T_SWITCH, V_STAGE_T0, V_EXTENT, N_V) = range(13)
# plan rows (``obj_plan``, ``palm_plan[i]``): x0 (3), xf (3), t0, duration
P_X0, P_XF, P_T0, P_DUR, N_PLAN = 0, 3, 6, 7, 8
EYE_ROW = 15  # palms (6), object (3), quaternion (4), scale, mode
PRO_ROW = 30  # xi (10), xi_dot (10), rendered torque (10)

RAD0_3, RAD4, RAD8, RAD10, RAD20 = (math.radians(d) for d in (0.3, 4.0, 8.0, 10.0, 20.0))
GRASP_ABOVE = 0.015  # palms a little above the object's centre: edges clear supports (m)
SLIP_FILTER_S = 0.0975  # time constant of the seen-slip low-pass (0.05 per 5 ms step)
VISUAL_NOISE_M = 0.001  # std of the seen positions' slowly varying error
VISUAL_NOISE_CORRELATION_S = 0.2  # its AR(1) correlation time
SLIP_WINDOW_S = 0.5  # the seen slip rate is measured over this window


class PlanState(NamedTuple):
    """The planning layer's state as arrays (see the index constants above)."""

    c: np.ndarray  # (N_C,) constants
    iv: np.ndarray  # (N_I,) int64
    fv: np.ndarray  # (N_V,) float
    steps: np.ndarray  # (capacity, 2) int64: kind, goal
    obj_plan: np.ndarray  # (N_PLAN,)
    palm_plan: np.ndarray  # (2, N_PLAN)
    final_goal: np.ndarray  # (3,)
    anchor: np.ndarray  # (3,)
    via: np.ndarray  # (2, 3)
    correction: np.ndarray  # (2, 3)
    vis_err: np.ndarray  # (3, 3)
    center: np.ndarray  # (5,)
    center0: np.ndarray  # (5,)
    obj0: np.ndarray  # (3,)
    nd_anchor: np.ndarray  # (5,)
    eye: np.ndarray  # (visual delay + 1, EYE_ROW) ring
    proprio: np.ndarray  # (proprioceptive delay + 1, PRO_ROW) ring
    lag: np.ndarray  # (bipedal lag + 1, 3) ring
    slip: np.ndarray  # (0.5 s + 1, 1) ring
    screw_rad: np.ndarray  # (4,) the screws' roll angles (rad)
    xi_eq: np.ndarray  # (2, 5) equilibrium command (rad, m), read by the compiled legs
    leg_noise: np.ndarray  # (plan_every, 2, 2, 5) the legs' normals for this period
    hand: np.ndarray  # (6,) hand force (N) and torque (N·m) on the object, world frame


# ------------------------------------------------------------------ construction

STEPS = (("grasp", "start"), ("carry", "front"), ("screws", None), ("carry", "scale_above"),
         ("carry", "scale"), ("release", None), ("weigh", None), ("grasp", "here"),
         ("carry", "final_above"), ("carry", "final"), ("release", None), ("rest", None))
SQUEEZE_START_M = 0.02  # how far inside the object's faces the palms aim at first


def _ring_rows(delay_s: float, dt_s: float) -> int:
    """Rows of the ring of a pure delay of ``delay_s`` sampled every ``dt_s``."""
    return max(0, int(round(delay_s / dt_s))) + 1


def new_plan_state(pp, trained, plan_every: int, max_plans: int) -> PlanState:
    """The planning layer of a participant ``pp`` (:class:`ParticipantParams`) trained on the
    strategy ``trained`` (:class:`~fourarm.params.Params`), before its first update; room
    for the steps a trial of ``max_plans`` updates can insert (at most two per update)."""
    from fourarm.control.telefunction import pose_map_coordinated, pose_map_uncoordinated
    from fourarm.params.geometry import SCALE_HALF_M

    dt = plan_every * trained.timing.control_dt_s
    m, sim = trained.mapping, trained.sim
    Yu, Yc = pose_map_uncoordinated(m), pose_map_coordinated(m)
    xo = np.array(trained.arm.attractor_offset_m, dtype=float)
    half = 0.5 * sim.rest_palm_separation_m
    c = np.zeros(N_C)
    c[C_DT] = dt
    c[C_H:C_H + 3] = sim.object_half_size_m
    c[C_FRONT:C_FRONT + 3] = sim.front_position_m
    c[C_SCALE_XY:C_SCALE_XY + 2] = sim.scale_xy_m
    c[C_FINAL_XY:C_FINAL_XY + 2] = sim.final_xy_m
    c[C_TABLE_Z] = sim.table_height_m
    c[C_SCALE_TOP] = sim.table_height_m + 2 * SCALE_HALF_M[2]
    c[C_XO:C_XO + 3] = xo
    c[C_REST:C_REST + 6] = np.array((xo + (0, half, 0), xo - (0, half, 0))).ravel()
    c[C_MIN_Z] = trained.arm.min_height_m
    c[C_YU10], c[C_YU01], c[C_YU22], c[C_YU33] = Yu[1, 0], Yu[0, 1], Yu[2, 2], Yu[3, 3]
    c[C_YC01], c[C_YC10], c[C_YC22], c[C_YC34] = Yc[0, 1], Yc[1, 0], Yc[2, 2], Yc[3, 4]
    c[C_ROLL_DZ] = math.radians(m.roll_deadzone_deg)
    c[C_YAW_DZ] = math.radians(m.yaw_deadzone_deg)
    c[C_YAW_LIM] = math.radians(pp.yaw_range_deg)
    c[C_SKILL], c[C_FITTS_A], c[C_FITTS_B] = pp.skill, pp.fitts_a_s, pp.fitts_b_s_per_bit
    c[C_REACTION], c[C_PERSIST] = pp.reaction_time_s, pp.persistence_s
    c[C_SCREW_LO], c[C_SCREW_HI] = pp.screw_time_s
    c[C_SCREW_TORQUE], c[C_SCREW_PUSH] = pp.screw_torque_nm, pp.screw_push_n
    c[C_SQUEEZE_RATE] = m.robot_range_squeeze_m_s
    a = math.exp(-dt / VISUAL_NOISE_CORRELATION_S)
    c[C_VIS_A], c[C_VIS_C] = a, math.sqrt(1 - a * a) * VISUAL_NOISE_M
    c[C_CLIM:C_CLIM + 3] = (np.array(trained.platform.joint_limit) * 0.9)[:3]
    c[C_COORD] = float(trained.coordination_assistance)
    c[C_J] = 1.0 if trained.coordination.dominant_foot == "right" else 0.0
    c[C_DOM] = 1.0 if pp.dominant_leg == "right" else 0.0
    c[C_SLIP_A] = 1.0 - math.exp(-dt / SLIP_FILTER_S)
    steps = np.zeros((len(STEPS) + 2 * max_plans + 2, 2), dtype=np.int64)
    for k, (kind, arg) in enumerate(STEPS):
        steps[k] = KINDS.index(kind), ARGS.index(arg)
    iv = np.zeros(N_I, dtype=np.int64)
    iv[I_NSTEPS] = len(STEPS)
    fv = np.zeros(N_V)
    fv[V_SQUEEZE] = SQUEEZE_START_M
    fv[V_EXTENT] = sim.object_half_size_m[1]
    z = np.zeros
    return PlanState(
        c, iv, fv, steps, z(N_PLAN), z((2, N_PLAN)), z(3), z(3), z((2, 3)), z((2, 3)), z((3, 3)),
        z(5), z(5), z(3), z(5), z((_ring_rows(pp.visual_delay_s, dt), EYE_ROW)),
        z((_ring_rows(pp.proprio_delay_s, dt), PRO_ROW)),
        z((_ring_rows(pp.bipedal_lag_s, dt), 3)), z((_ring_rows(SLIP_WINDOW_S, dt), 1)),
        np.radians(np.array(SCREW_ANGLES_DEG, dtype=float)), z((2, 5)),
        z((plan_every, 2, 2, 5)), z(6))


# ------------------------------------------------------------------ compiled helpers


# Copies and fills are explicit loops: numba compiles a slice assignment or an array
# expression afresh at every place it appears, which made the first compile slow.


@inline
def _copy1(dst, src):
    for r in range(dst.shape[0]):
        dst[r] = src[r]


@inline
def _copy2(dst, src):
    for i in range(dst.shape[0]):
        for r in range(dst.shape[1]):
            dst[i, r] = src[i, r]


@inline
def _fill1(dst, value):
    for r in range(dst.shape[0]):
        dst[r] = value


@inline
def _fill2(dst, value):
    for i in range(dst.shape[0]):
        for r in range(dst.shape[1]):
            dst[i, r] = value


@inline
def _push(ring, iv, counter, values):
    """``DelayLine.push``: store ``values`` (1-D), return the ring row of the delayed value."""
    n = iv[counter]
    cap = ring.shape[0]
    _copy1(ring[n % cap], values)
    iv[counter] = n + 1
    oldest = n - (cap - 1) if n >= cap - 1 else 0
    return oldest % cap


@inline
def _norm3(a0, a1, a2):
    return math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)


@inline
def _mj_fraction(t0, dur, t):
    """Minimum-jerk fraction s(tau), tau = (t - t0) / dur clamped to [0, 1]: a move from x0
    to xf is at x0 + (xf - x0) s (``motor.minimum_jerk``, ``_Plan.at``)."""
    tau = min(max((t - t0) / dur, 0.0), 1.0)
    return math.pow(tau, 3.0) * (10 - 15 * tau + 6 * tau * tau)


@inline
def _plan_at(pl, t, out):
    """``_Plan.at`` of a plan row into ``out`` (3,)."""
    if pl[P_DUR] <= 0:
        for r in range(3):
            out[r] = pl[P_XF + r]
        return
    s = _mj_fraction(pl[P_T0], pl[P_DUR], t)
    for r in range(3):
        out[r] = pl[P_X0 + r] + (pl[P_XF + r] - pl[P_X0 + r]) * s


@inline
def _plan_set(pl, x0, xf, t0, dur):
    for r in range(3):
        pl[P_X0 + r] = x0[r]
        pl[P_XF + r] = xf[r]
    pl[P_T0] = t0
    pl[P_DUR] = dur


@inline
def _plan_done(pl, t):
    return t >= pl[P_T0] + pl[P_DUR]


@inline
def _move_time(c, distance):
    """``VirtualParticipant._move_time``: twice Fitts' time for a 2 cm target."""
    return (c[C_FITTS_A] + c[C_FITTS_B] * math.log2(abs(distance) / 0.02 + 1.0)) * 2.0


@inline
def _kind(s):
    k = min(s.iv[I_STEP], s.iv[I_NSTEPS] - 1)
    return s.steps[k, 0], s.steps[k, 1]


@inline
def _insert_step(s, kind, arg):
    """``steps.insert(step, (kind, arg))``."""
    n, at = s.iv[I_NSTEPS], s.iv[I_STEP]
    if n >= s.steps.shape[0]:  # pack() leaves room for two per planning update
        raise IndexError("fastplan: the step list is full")
    for k in range(n, at, -1):
        s.steps[k, 0], s.steps[k, 1] = s.steps[k - 1, 0], s.steps[k - 1, 1]
    s.steps[at, 0], s.steps[at, 1] = kind, arg
    s.iv[I_NSTEPS] = n + 1


@inline
def _advance(s, t):
    """``VirtualParticipant._advance``: the next sub-task."""
    _fill2(s.correction, 0.0)
    s.iv[I_STEP] += 1
    s.fv[V_STEP_T0] = t
    s.fv[V_WAIT] = t + s.c[C_REACTION]
    s.iv[I_OBJ_PLAN] = 0
    s.iv[I_FINAL_GOAL] = 0
    s.iv[I_PALM_PLAN] = 0
    s.fv[V_STABLE] = 0.0
    s.fv[V_CONTACT] = 0.0
    if s.iv[I_STEP] >= s.iv[I_NSTEPS]:
        s.iv[I_DONE] = 1


@inline
def _gaps(s, palms, obj):
    ext = s.fv[V_EXTENT]
    return palms[0, 1] - (obj[1] + ext), (obj[1] - ext) - palms[1, 1]


@inline
def _lost(s, palms, obj):
    gl, gr = _gaps(s, palms, obj)
    return gl > 0.03 or gr > 0.03 or obj[2] - (palms[0, 2] + palms[1, 2]) / 2 < -0.06


@inline
def _grip_targets(s, centre, out):
    g = s.c[C_H + 1] - s.fv[V_SQUEEZE]
    for r in range(3):
        out[0, r] = centre[r]
        out[1, r] = centre[r]
    out[0, 1] = centre[1] + g
    out[1, 1] = centre[1] - g


@inline
def _hold_targets(s, palms, out):
    if s.iv[I_OBJ_PLAN] == 0:
        _copy2(out, palms)
    else:
        _grip_targets(s, s.obj_plan[P_XF:P_XF + 3], out)


@inline
def _goal(s, arg, obj, out):
    c = s.c
    if arg == A_FRONT:
        _copy1(out, c[C_FRONT:C_FRONT + 3])
    elif arg == A_SCALE_ABOVE or arg == A_SCALE or arg == A_FINAL_ABOVE or arg == A_FINAL:
        if arg == A_SCALE_ABOVE or arg == A_SCALE:
            out[0], out[1] = c[C_SCALE_XY], c[C_SCALE_XY + 1]
            rest_z = c[C_SCALE_TOP] + c[C_H + 2]
        else:
            out[0], out[1] = c[C_FINAL_XY], c[C_FINAL_XY + 1]
            rest_z = c[C_TABLE_Z] + c[C_H + 2]
        out[2] = rest_z + (0.04 if arg == A_SCALE_ABOVE or arg == A_FINAL_ABOVE else 0.002)
    else:
        _copy1(out, obj)


@inline
def _update_slip(s, palms, obj):
    """``VirtualParticipant._update_slip``."""
    fv, iv = s.fv, s.iv
    rel = obj[2] - (palms[0, 2] + palms[1, 2]) / 2
    if iv[I_SLIP_SET] == 0:
        fv[V_SLIP_REL] = rel
        iv[I_SLIP_SET] = 1
    else:
        fv[V_SLIP_REL] = fv[V_SLIP_REL] + s.c[C_SLIP_A] * (rel - fv[V_SLIP_REL])
    row = _push(s.slip, iv, I_SLIP_N, fv[V_SLIP_REL:V_SLIP_REL + 1])
    fv[V_SLIP_RATE] = (fv[V_SLIP_REL] - s.slip[row, 0]) / SLIP_WINDOW_S
    kind = _kind(s)[0]
    holding = (kind == K_CARRY or kind == K_SCREWS) and iv[I_OBJ_PLAN] == 1
    dt, lim = s.c[C_DT], 1.5 * s.c[C_YAW_LIM]
    if holding and fv[V_SLIP_RATE] < -0.01:
        fv[V_SQUEEZE] = min(fv[V_SQUEEZE] + 0.04 * dt, 0.12)
        fv[V_SQ_YAW] = min(fv[V_SQ_YAW] + RAD10 * dt, lim)
    elif holding:
        fv[V_SQUEEZE] = max(fv[V_SQUEEZE] - 0.002 * dt, 0.015)
        fv[V_SQ_YAW] = max(fv[V_SQ_YAW] - RAD0_3 * dt, 0.0)


# ------------------------------------------------------------------ the sub-tasks


@inline
def _do_grasp(s, t, palms, obj, coordinated, mode, felt_l, felt_r, targets):
    """``VirtualParticipant._do_grasp``."""
    c, iv, fv = s.c, s.iv, s.fv
    dt, h1 = c[C_DT], c[C_H + 1]
    pre = np.empty((2, 3))
    for r in range(3):
        pre[0, r] = obj[r]
        pre[1, r] = obj[r]
    pre[0, 1] = obj[1] + (h1 + 0.06)
    pre[1, 1] = obj[1] - (h1 + 0.06)
    pre[0, 2] = pre[1, 2] = max(obj[2], c[C_MIN_Z])
    if iv[I_PALM_PLAN] == 0:  # first open sideways in front of the object, then around
        for i in range(2):
            s.via[i, 0] = min(palms[i, 0], -0.35)
            s.via[i, 1] = pre[i, 1]
            s.via[i, 2] = palms[i, 2]
            via = s.via[i]
            d = _norm3(via[0] - palms[i, 0], via[1] - palms[i, 1], via[2] - palms[i, 2]) + \
                _norm3(pre[i, 0] - via[0], pre[i, 1] - via[1], pre[i, 2] - via[2])
            _plan_set(s.palm_plan[i], palms[i], pre[i], t, _move_time(c, d))
        iv[I_PALM_PLAN] = 1
        iv[I_STAGE] = S_APPROACH
        fv[V_SQUEEZE] = max(fv[V_SQUEEZE], 0.02)
    if mode == M_RELEASED and c[C_COORD] == 1.0:
        fv[V_SQ_YAW] = min(fv[V_SQ_YAW] + RAD10 * dt, 1.5 * c[C_YAW_LIM])
        _copy2(targets, palms)
        return
    if iv[I_STAGE] == S_APPROACH:
        if _plan_done(s.palm_plan[0], t) and _plan_done(s.palm_plan[1], t):
            iv[I_STAGE], fv[V_STAGE_T0] = S_TOUCH, t
            _copy1(s.anchor, obj)
            s.anchor[2] = max(obj[2] + GRASP_ABOVE, c[C_MIN_Z])
        for i in range(2):
            pl = s.palm_plan[i]
            dur = pl[P_DUR]
            sp = min(max((t - pl[P_T0]) / dur, 0.0), 1.0)
            if sp < 1.0:  # minimum_jerk(a, b, (s % 0.5) dur, dur / 2), a -> via -> xf
                m = _mj_fraction(0.0, 0.5 * dur, (sp % 0.5) * dur)
                for r in range(3):
                    a = pl[P_X0 + r] if sp < 0.5 else s.via[i, r]
                    b = s.via[i, r] if sp < 0.5 else pl[P_XF + r]
                    targets[i, r] = a + (b - a) * m
            else:
                for r in range(3):
                    targets[i, r] = pl[P_XF + r]
        return
    gl, gr = _gaps(s, palms, obj)
    if iv[I_STAGE] == S_TOUCH:
        if (gl < 0.01 and gr < 0.01) or t - fv[V_STAGE_T0] > 2.5:
            iv[I_STAGE], fv[V_STAGE_T0] = S_SQUEEZE, t
        g = h1 + 0.003
        for r in range(3):
            targets[0, r] = s.anchor[r]
            targets[1, r] = s.anchor[r]
        targets[0, 1] = s.anchor[1] + g
        targets[1, 1] = s.anchor[1] - g
        return
    _grip_targets(s, s.anchor, targets)
    if felt_l > 4.0 and felt_r > 4.0:
        fv[V_CONTACT] = fv[V_CONTACT] + dt
    if (fv[V_CONTACT] > 0.2 and c[C_COORD] == 0.0) or coordinated:
        _advance(s, t)  # (the object plan it sets first is reset by _advance)
    elif t - fv[V_STAGE_T0] > 1.5:
        fv[V_SQUEEZE] = min(fv[V_SQUEEZE] + 0.03 * dt, 0.12)


@inline
def _do_carry(s, t, palms, obj, arg, targets):
    """``VirtualParticipant._do_carry``."""
    iv, fv = s.iv, s.fv
    goal = np.empty(3)
    _goal(s, arg, obj, goal)
    if _lost(s, palms, obj):
        _insert_step(s, K_GRASP, A_HERE)
        fv[V_STEP_T0] = t
        iv[I_PALM_PLAN] = 0
        iv[I_OBJ_PLAN] = 0
        _fill2(s.correction, 0.0)
        _copy2(targets, palms)
        return
    far = math.sqrt((goal[0] - obj[0]) ** 2 + (goal[1] - obj[1]) ** 2) > 0.05
    op = s.obj_plan
    fg = s.final_goal
    if iv[I_OBJ_PLAN] == 0 or iv[I_FINAL_GOAL] == 0 or \
            _norm3(fg[0] - goal[0], fg[1] - goal[1], fg[2] - goal[2]) > 1e-6:
        _copy1(fg, goal)
        iv[I_FINAL_GOAL] = 1
        first = np.empty(3)
        if far and obj[2] < goal[2] + 0.03:  # from a support, lift first, then move across
            first[0], first[1], first[2] = obj[0] + 0.0, obj[1] + 0.0, obj[2] + 0.08
        else:
            _copy1(first, goal)
        d = _norm3(first[0] - obj[0], first[1] - obj[1], first[2] - obj[2])
        _plan_set(op, obj, first, t, _move_time(s.c, d) + 0.5)
        iv[I_OBJ_PLAN] = 1
    elif _plan_done(op, t) and _norm3(op[3] - goal[0], op[4] - goal[1], op[5] - goal[2]) > \
            1e-6 and _norm3(obj[0] - op[3], obj[1] - op[4], obj[2] - op[5]) < 0.03:
        d = _norm3(goal[0] - obj[0], goal[1] - obj[1], goal[2] - obj[2])
        xf = np.empty(3)
        _copy1(xf, op[P_XF:P_XF + 3])
        _plan_set(op, xf, goal, t, _move_time(s.c, d) + 0.5)
    target = np.empty(3)
    _plan_at(op, t, target)
    if _plan_done(op, t) and _norm3(op[3] - goal[0], op[4] - goal[1], op[5] - goal[2]) < \
            1e-6 and _norm3(obj[0] - goal[0], obj[1] - goal[1], obj[2] - goal[2]) < 0.02:
        fv[V_STABLE] += s.c[C_DT]
        if fv[V_STABLE] > 0.3:
            _advance(s, t)
            _plan_set(op, goal, goal, t, 0.0)
            iv[I_OBJ_PLAN] = 1
    _grip_targets(s, target, targets)


@inline
def _do_screws(s, rng, t, palms, obj, quat, targets):
    """``VirtualParticipant._do_screws``; returns the roll rate (rad/s)."""
    c, iv, fv = s.c, s.iv, s.fv
    front = c[C_FRONT:C_FRONT + 3]
    if iv[I_OBJ_PLAN] == 0:
        _plan_set(s.obj_plan, front, front, t, 0.0)
        iv[I_OBJ_PLAN] = 1
    _grip_targets(s, front, targets)
    if _lost(s, palms, obj):
        _insert_step(s, K_CARRY, A_FRONT)
        _insert_step(s, K_GRASP, A_HERE)
        iv[I_PALM_PLAN] = 0
        iv[I_OBJ_PLAN] = 0
        _copy2(targets, palms)
        return 0.0
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    angle = math.atan2(2 * (x * z + w * y), 1 - 2 * (x * x + y * y))
    want = s.screw_rad[iv[I_SCREW_K]]
    err = want - angle
    if abs(err) > RAD8 and fv[V_SCREW_LEFT] <= 0:
        return min(max(2.0 * err, -1.2), 1.2)  # rotate with roll
    if fv[V_SCREW_LEFT] <= 0:
        fv[V_SCREW_LEFT] = rng.uniform(c[C_SCREW_LO], c[C_SCREW_HI])
        fv[V_SQUEEZE] = min(fv[V_SQUEEZE] + 0.02, 0.12)  # anticipatory grip
        fv[V_SQ_YAW] = min(fv[V_SQ_YAW] + RAD4, 1.5 * c[C_YAW_LIM])
    ax0, ax2 = math.sin(angle - want), math.cos(angle - want)
    phase = 2 * math.pi * 1.0 * t
    torque = c[C_SCREW_TORQUE] * 0.5 * (1 + math.sin(phase))
    s.hand[3], s.hand[4], s.hand[5] = torque * ax0, torque * 0.0, torque * ax2
    push = -c[C_SCREW_PUSH]
    s.hand[0], s.hand[1], s.hand[2] = push * ax0, push * 0.0, push * ax2
    fv[V_SCREW_LEFT] -= c[C_DT]
    if fv[V_SCREW_LEFT] <= 0:
        iv[I_SCREWS_DONE] += 1
        iv[I_SCREW_K] += 1
        fv[V_SCREW_LEFT] = 0.0
        if iv[I_SCREW_K] >= s.screw_rad.shape[0]:
            _advance(s, t)
    return 0.0


@inline
def _do_release(s, t, palms, obj, mode, targets):
    """``VirtualParticipant._do_release``; returns whether to open the grasp (coordinated)."""
    c = s.c
    gl, gr = _gaps(s, palms, obj)
    if (mode == M_COORDINATED or mode == M_RELEASED) and c[C_COORD] == 1.0:
        _hold_targets(s, palms, targets)
        return True
    if mode == M_FETCHING:
        _copy2(targets, palms)
        return False
    wide = c[C_H + 1] + min(0.09 + 0.05 * max(t - s.fv[V_STEP_T0] - 1.0, 0.0), 0.25)
    for i in range(2):
        targets[i, 0] = obj[0] + 0.0
        targets[i, 2] = palms[i, 2]
    targets[0, 1] = obj[1] + wide
    targets[1, 1] = obj[1] - wide
    if gl > 0.03 and gr > 0.03:
        _advance(s, t)
    return False


# ------------------------------------------------------------------ the feet


@inline
def _roll_for(c, rate):
    if rate == 0.0:
        return 0.0
    return math.copysign(c[C_ROLL_DZ] + abs(rate) / c[C_YU33], rate)


@inline
def _feet_for_attractors(c, targets, xi):
    for i in range(2):
        xi[i, 0] = (targets[i, 1] - c[C_XO + 1]) / c[C_YU10]
        xi[i, 1] = (targets[i, 0] - c[C_XO]) / c[C_YU01]
        xi[i, 2] = (targets[i, 2] - c[C_XO + 2]) / c[C_YU22]
        xi[i, 3] = 0.0
        xi[i, 4] = 0.0


@inline
def _sign(v):
    return 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)


@inline
def _equilibrium(s, t, targets, palms, obj, coordinated, mode, roll_rate, open_grasp, pro):
    """``VirtualParticipant._equilibrium``: the feet's equilibrium poses into ``s.xi_eq``."""
    c, iv, fv = s.c, s.iv, s.fv
    k = c[C_SKILL]
    dt = c[C_DT]
    dom = int(c[C_DOM])
    nd = 1 - dom
    xi = s.xi_eq
    if coordinated:
        j = int(c[C_J])
        cx = s.center
        if iv[I_CENTER] == 0:
            for r in range(5):
                cx[r] = s.proprio[pro, 5 * j + r] if r < 3 else 0.0
            _copy1(s.center0, cx)
            for r in range(3):
                s.obj0[r] = (palms[0, r] + palms[1, r]) / 2
            iv[I_CENTER] = 1
        centre = np.empty(3)
        for r in range(3):
            centre[r] = (palms[0, r] + palms[1, r]) / 2
        err = np.empty(3)
        if _kind(s)[0] == K_GRASP:  # (re)grasp while coordinated: palms around the object
            for r in range(3):
                err[r] = obj[r] - centre[r]
            err[2] = max(obj[2], c[C_MIN_Z]) - centre[2]
        else:
            goal = np.empty(3)
            if iv[I_OBJ_PLAN] == 1:
                _plan_at(s.obj_plan, t, goal)
            else:
                _copy1(goal, obj)
            for r in range(3):
                err[r] = goal[r] - obj[r]
        gain = (1.0 + 2.0 * k) * dt
        step = np.empty(3)
        led = np.empty(3)
        led[0] = (cx[1] - s.center0[1]) * c[C_YC01] - (centre[0] - s.obj0[0])
        led[1] = (cx[0] - s.center0[0]) * c[C_YC10] - (centre[1] - s.obj0[1])
        led[2] = (cx[2] - s.center0[2]) * c[C_YC22] - (centre[2] - s.obj0[2])
        for r in range(3):
            step[r] = gain * err[r]
            if _sign(step[r]) == _sign(led[r]):  # do not push on while the robots lag
                step[r] = step[r] * (1.0 if abs(led[r]) < 0.04 else 0.0)
        cx[0] += step[1] / c[C_YC10]
        cx[1] += step[0] / c[C_YC01]
        cx[2] += step[2] / c[C_YC22]
        for r in range(3):
            lim = c[C_CLIM + r]
            cx[r] = min(max(cx[r], -lim), lim)
        _fill2(xi, 0.0)
        _copy1(xi[j], cx)
        sign = 1.0 if j == 1 else -1.0  # positive squeeze = internal rotation
        if open_grasp:  # open as fast as the mapping allows
            xi[j, 4] = -sign * (c[C_YAW_DZ] + c[C_SQUEEZE_RATE] / c[C_YC34])
        else:
            sq = fv[V_SQ_YAW]
            xi[j, 4] = sign * (c[C_YAW_DZ] + sq) if sq > 0 else 0.0
        xi[j, 3] = _roll_for(c, roll_rate)
        o = 1 - j
        if iv[I_ND_ANCHOR] == 0:
            _copy1(s.nd_anchor, cx)
            iv[I_ND_ANCHOR] = 1
        t_sw = fv[V_T_SWITCH] if (iv[I_T_SWITCH] == 1 and fv[V_T_SWITCH] != 0.0) else t
        w = math.exp(-(t - t_sw) / max(c[C_PERSIST], 1e-3))
        for r in range(3):
            xi[o, r] = w * (cx[r] - s.nd_anchor[r])
        return
    iv[I_CENTER] = 0
    if mode == M_FETCHING:
        _feet_for_attractors(c, palms, xi)
        return
    err = np.empty((2, 3))
    for i in range(2):
        for r in range(3):
            err[i, r] = targets[i, r] - palms[i, r]
    if iv[I_OBJ_PLAN] == 1:
        # holding: correct where the object is (common mode) and the palms' difference
        at = np.empty(3)
        _plan_at(s.obj_plan, t, at)
        for r in range(3):
            mean = (err[0, r] + err[1, r]) / 2
            for i in range(2):
                err[i, r] = (err[i, r] - mean) + (at[r] - obj[r])
        for i in range(2):
            err[i, 1] = at[1] - obj[1]
    elif _kind(s)[0] == K_GRASP and iv[I_STAGE] != S_APPROACH:
        for i in range(2):
            err[i, 1] = 0.0
    gain = 1.5 * k * dt
    goal = np.empty((2, 3))
    for i in range(2):
        for r in range(3):
            cr = s.correction[i, r] + gain * err[i, r]
            cr = min(max(cr, -0.05), 0.05)
            s.correction[i, r] = cr
            goal[i, r] = targets[i, r] + cr
    row = _push(s.lag, iv, I_LAG_N, goal[nd])
    if abs(goal[dom, 1] - palms[dom, 1]) > 0.03:  # moving sideways: the other foot lags
        _copy1(goal[nd], s.lag[row])
    _feet_for_attractors(c, goal, xi)
    xi[1, 3] = _roll_for(c, roll_rate)
    xi[0, 3] = -_roll_for(c, roll_rate)


# ------------------------------------------------------------------ one update


@jit
def plan(s, pbuf, rng, leg_rng):
    """``VirtualParticipant.plan`` on the percept buffer ``pbuf``: updates ``s.xi_eq``,
    ``s.hand`` and ``s.leg_noise``, draws from ``rng`` (vision, screws) and ``leg_rng``."""
    c, iv, fv = s.c, s.iv, s.fv
    t = pbuf[P_T]
    dt = c[C_DT]
    pro = _push(s.proprio, iv, I_PRO_N, pbuf[P_XI:P_T])
    ln = s.leg_noise
    for a in range(ln.shape[0]):
        for b in range(2):
            for e in range(2):
                for r in range(5):
                    ln[a, b, e, r] = leg_rng.standard_normal()
    # eyes: delayed, with a slowly varying (AR(1)) estimation error
    eye_in = np.empty(EYE_ROW)
    _copy1(eye_in[:14], pbuf[P_PALMS:P_XI])
    eye_in[14] = pbuf[P_MODE]
    seen = s.eye[_push(s.eye, iv, I_EYE_N, eye_in)]
    va, vc = c[C_VIS_A], c[C_VIS_C]
    for a in range(3):
        for b in range(3):
            s.vis_err[a, b] = va * s.vis_err[a, b] + vc * rng.standard_normal()
    palms = np.empty((2, 3))
    obj = np.empty(3)
    for r in range(3):
        palms[0, r] = seen[r] + s.vis_err[0, r]
        palms[1, r] = seen[3 + r] + s.vis_err[1, r]
        obj[r] = seen[6 + r] + s.vis_err[2, r]
    quat = np.empty(4)
    _copy1(quat, seen[9:13])
    scale = seen[13]
    mode = int(seen[14])
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    fv[V_EXTENT] = (abs(2 * (x * y + w * z)) * c[C_H] + abs(1 - 2 * (x * x + z * z)) *
                    c[C_H + 1] + abs(2 * (y * z - w * x)) * c[C_H + 2])
    if mode != iv[I_LAST_MODE]:
        iv[I_MODE_SWITCHES] += 1
        if mode == M_COORDINATED and iv[I_LAST_MODE] == M_INDIVIDUAL:
            fv[V_T_SWITCH], iv[I_T_SWITCH] = t, 1
            iv[I_ND_ANCHOR] = 0
        iv[I_LAST_MODE] = mode
    coordinated = (mode == M_COORDINATED or mode == M_RELEASED) and c[C_COORD] == 1.0
    _update_slip(s, palms, obj)
    if mode == M_RELEASED and _kind(s)[0] != K_RELEASE:
        # the display shows the grasp lost while I meant to hold it: close with yaw
        fv[V_SQ_YAW] = min(fv[V_SQ_YAW] + RAD20 * dt, 1.5 * c[C_YAW_LIM])
    kind, arg = _kind(s)
    _fill1(s.hand, 0.0)
    roll_rate = 0.0
    open_grasp = False
    targets = np.empty((2, 3))
    if iv[I_DONE] == 1 or t < fv[V_WAIT]:
        _hold_targets(s, palms, targets)
    elif kind == K_GRASP:
        felt_l = -s.proprio[pro, 20]  # outward push on each foot (rendered torque, late)
        felt_r = s.proprio[pro, 25]
        _do_grasp(s, t, palms, obj, coordinated, mode, felt_l, felt_r, targets)
    elif kind == K_CARRY:
        _do_carry(s, t, palms, obj, arg, targets)
    elif kind == K_SCREWS:
        roll_rate = _do_screws(s, rng, t, palms, obj, quat, targets)
    elif kind == K_RELEASE:
        open_grasp = _do_release(s, t, palms, obj, mode, targets)
    elif kind == K_WEIGH:
        _hold_targets(s, palms, targets)
        fv[V_STABLE] = fv[V_STABLE] + dt if abs(scale - 0.0) > 0.1 else 0.0
        if fv[V_STABLE] > 1.0:
            _advance(s, t)
    else:  # rest
        far = 0.0
        for i in range(2):
            for r in range(3):
                targets[i, r] = c[C_REST + 3 * i + r]
            far = max(far, _norm3(palms[i, 0] - targets[i, 0], palms[i, 1] - targets[i, 1],
                                  palms[i, 2] - targets[i, 2]))
        if far < 0.03:
            _advance(s, t)
    _equilibrium(s, t, targets, palms, obj, coordinated, mode, roll_rate, open_grasp, pro)
