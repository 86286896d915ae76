"""The virtual participant's planning layer: senses, the task plan, the equilibrium command.

Once per planning period (:func:`plan`), from the percept buffer the closed loop writes
(``fourarm.percept``):

- senses: the palms, the object and the scale seen ``visual_delay_s`` late with a slowly
  varying (AR(1)) error, the mode display; the platform pose and the rendered torque felt
  ``proprio_delay_s`` late (delay lines as rings);
- the task plan over the eight sub-tasks (:data:`STEPS`): grasp (approach around the object,
  touch, squeeze until the grasp is felt or shown), carry (minimum-jerk moves of the object
  with Fitts durations, lifting from a support first), screws (roll to each screw, the hands'
  key torque and push), release, weigh, rest; a lost object inserts a new grasp;
- the neural equilibrium command ``xi_eq`` of both feet (visual correction of the palms, or
  of the object when coordinated, through the learned pose maps), the hands' wrench.

One implementation, compiled (plain Python under ``NUMBA_DISABLE_JIT=1``). Its constants are
:class:`PlannerConstants` (from :class:`~fourarm.operator.population.ParticipantParams`, its
``tuning`` and the trained strategy's parameters), its memory :class:`PlanMemory`; both are
held as one-element record arrays in a :class:`PlanState`, and every function reads their
fields by name (``k = s.k[0]``, ``st = s.m[0]``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fourarm.control.spatial import copy1, copy2, fill1, fill2
from fourarm.jit import as_record, jit
from fourarm.operator.motor import fitts_time, minimum_jerk_fraction
from fourarm.params.geometry import SCALE_HALF_M, SCREW_ANGLES_DEG
from fourarm.percept import MODE_NAMES, P_MODE, P_PALMS, P_T, P_XI

# step kinds and goals: the task plan as integer pairs (kind, goal)
KINDS = ("grasp", "carry", "screws", "release", "weigh", "rest")
GOALS = (None, "start", "here", "front", "scale_above", "scale", "final_above", "final")
K_GRASP, K_CARRY, K_SCREWS, K_RELEASE, K_WEIGH, K_REST = range(6)
G_NONE, G_START, G_HERE, G_FRONT, G_SCALE_ABOVE, G_SCALE, G_FINAL_ABOVE, G_FINAL = range(8)
STEPS = (("grasp", "start"), ("carry", "front"), ("screws", None), ("carry", "scale_above"),
         ("carry", "scale"), ("release", None), ("weigh", None), ("grasp", "here"),
         ("carry", "final_above"), ("carry", "final"), ("release", None), ("rest", None))
M_INDIVIDUAL, M_COORDINATED, M_RELEASED, M_FETCHING = (
    MODE_NAMES.index(m) for m in ("individual", "coordinated", "released", "fetching"))
STAGES = ("approach", "touch", "squeeze")  # of a grasp
S_APPROACH, S_TOUCH, S_SQUEEZE = range(3)
# a move (minimum jerk from x0 to xf from time t0 on): a row x0 (3), xf (3), t0, duration
MOVE_X0, MOVE_XF, MOVE_T0, MOVE_DURATION, MOVE_SIZE = 0, 3, 6, 7, 8
# the rings' rows: what the eyes see (the percept's palms, object, quaternion, scale, then
# the mode) and what the feet feel (its xi, xi_dot and rendered torque)
EYE_ROW = P_XI - P_PALMS + 1
PROPRIO_ROW = P_T - P_XI
FELT_TAU_LEFT_X, FELT_TAU_RIGHT_X = 20, 25  # x of each foot's rendered torque in a row


class PlannerConstants(NamedTuple):
    """What the participant knows and how it acts (SI units, world frame)."""

    dt_s: float  # planning period
    half_size_m: np.ndarray  # (3,) the object's half sizes
    front_m: np.ndarray  # (3,) where the object is held for the screws
    scale_xy_m: np.ndarray  # (2,)
    final_xy_m: np.ndarray  # (2,)
    table_z_m: float
    scale_top_m: float
    attractor_offset_m: np.ndarray  # (3,) x_o of the learned map
    rest_m: np.ndarray  # (2, 3) the palms' rest pose
    min_z_m: float  # the robots' minimum height (learned)
    map_x_per_foot_y: float  # the learned pose maps (eqs. 8, 21): Upsilon_p^U[0, 1] ...
    map_y_per_foot_x: float  # ... [1, 0]
    map_z_per_pitch: float  # ... [2, 2]
    map_omega_per_roll: float  # ... [3, 3]
    cmap_x_per_foot_y: float  # Upsilon_p^C[0, 1]
    cmap_y_per_foot_x: float  # Upsilon_p^C[1, 0]
    cmap_z_per_pitch: float  # Upsilon_p^C[2, 2]
    cmap_squeeze_per_yaw: float  # Upsilon_p^C[3, 4]
    roll_deadzone_rad: float
    yaw_deadzone_rad: float
    squeeze_speed_max_m_s: float  # the mapping's squeeze range
    centre_limit: np.ndarray  # (3,) coordinated centre command bound (platform units)
    coordinates_after_grasp: bool  # learned in training: C and C+F
    mapping_foot: int  # j: the foot that drives both robots once coordinated
    dominant_leg: int
    yaw_range_rad: float
    skill: float
    fitts_a_s: float
    fitts_b_s_per_bit: float
    reaction_time_s: float
    persistence_s: float
    screw_time_min_s: float
    screw_time_max_s: float
    screw_torque_nm: float
    screw_push_n: float
    vision_ar_a: float  # AR(1) coefficient of the seen error per period
    vision_ar_c: float  # its innovation std (m)
    slip_filter_a: float  # low-pass coefficient of the seen slip per period
    # ParticipantTuning (fourarm.operator.population), angles in rad
    grasp_clearance_m: float
    grasp_approach_x_max_m: float
    grasp_squeeze_start_m: float
    grasp_above_centre_m: float
    grasp_touch_gap_m: float
    grasp_touch_timeout_s: float
    grasp_touch_aim_m: float
    grasp_felt_threshold_n: float
    grasp_felt_duration_s: float
    grasp_squeeze_wait_s: float
    grasp_squeeze_rate_m_s: float
    squeeze_max_m: float
    squeeze_min_m: float
    squeeze_yaw_max_rad: float
    released_close_rate_rad_s: float
    released_alarm_rate_rad_s: float
    slip_window_s: float
    slip_rate_threshold_m_s: float
    slip_squeeze_rate_m_s: float
    slip_yaw_rate_rad_s: float
    relax_squeeze_rate_m_s: float
    relax_yaw_rate_rad_s: float
    carry_lift_m: float
    carry_far_m: float
    carry_support_margin_m: float
    move_extra_s: float
    carry_replan_tolerance_m: float
    carry_arrival_tolerance_m: float
    carry_settle_s: float
    place_above_m: float
    place_clearance_m: float
    screw_angle_tolerance_rad: float
    screw_roll_gain_per_s: float
    screw_roll_rate_max_rad_s: float
    screw_anticipation_squeeze_m: float
    screw_anticipation_yaw_rad: float
    screw_key_frequency_hz: float
    release_open_m: float
    release_open_rate_m_s: float
    release_open_delay_s: float
    release_open_max_m: float
    release_gap_m: float
    lost_gap_m: float
    lost_drop_m: float
    stall_s: float
    stall_move_m: float
    open_centre_margin_m: float
    weigh_reading_kg: float
    weigh_stable_s: float
    rest_tolerance_m: float
    coordinated_gain_per_skill: float
    lead_limit_m: float
    correction_gain_per_skill: float
    correction_max_m: float
    sideways_m: float
    fitts_target_width_m: float
    move_time_factor: float
    screw_rad: np.ndarray  # (4,) the screws' roll angles


class PlanMemory(NamedTuple):
    """What the planning layer remembers between updates (one record, updated in place)."""

    n_steps: int  # steps in the task plan
    step: int  # the current step
    done: bool  # the task is over
    tick: int  # control ticks so far (the legs run every tick)
    step_t0_s: float  # when the current step began
    wait_until_s: float  # reaction time after a step
    stage: int  # of a grasp: approach, touch, squeeze
    stage_t0_s: float
    squeeze_m: float  # how far inside the faces the palms aim
    squeeze_yaw_rad: float  # the squeeze yaw (coordinated)
    contact_s: float  # how long the grasp has been felt
    stable_s: float  # how long at the goal (or reading the scale)
    screw_k: int  # the next screw
    screws_done: int
    screw_left_s: float  # time left on the current screw
    mode_switches: int  # mode changes seen on the display
    last_mode: int  # the mode last seen
    has_t_switch: bool
    t_switch_s: float  # when coordination was first seen
    has_slip: bool
    slip_rel_m: float  # the seen height of the object relative to the palms
    slip_rate_m_s: float
    extent_y_m: float  # the seen extent of the object along y
    has_obj_move: bool
    obj_move: np.ndarray  # (MOVE_SIZE,) the object's move (carrying)
    has_palm_moves: bool
    palm_moves: np.ndarray  # (2, MOVE_SIZE) the palms' moves (grasp approach)
    has_final_goal: bool
    final_goal: np.ndarray  # (3,) the carry's goal
    anchor: np.ndarray  # (3,) where the palms grasp
    via: np.ndarray  # (2, 3) the approach's via points
    correction: np.ndarray  # (2, 3) visual correction of the palms' targets
    vis_err: np.ndarray  # (3, 3) seen error of the palms and the object (AR(1))
    has_centre: bool
    centre_xi: np.ndarray  # (5,) coordinated: the driving foot's command
    centre_xi0: np.ndarray  # (5,) ... at the switch
    palms_centre0: np.ndarray  # (3,) the palms' centre at the switch
    has_nd_anchor: bool
    nd_anchor: np.ndarray  # (5,) the other foot's anchor after the switch
    xi_eq: np.ndarray  # (2, 5) the equilibrium command (m, rad), read by the legs
    hand: np.ndarray  # (6,) the hands' force (N) and torque (N·m) on the object
    opening: bool  # coordinated mapping, object lost or no progress: open with yaw
    progress_t_s: float  # when progress was last seen
    progress_obj: np.ndarray  # (3,) where the object was seen then
    progress_step: int  # the step then
    progress_screws: int  # the screws done then
    progress_mode: int  # the mode shown then
    progress_stage: int  # the grasp's stage then
    retries: int  # tries of another way in the current step
    eye_n: int  # pushes into each delay ring so far
    proprio_n: int
    lag_n: int
    slip_n: int


class PlanState(NamedTuple):
    """The planning layer: its constants and memory (one-element record arrays; compiled
    code reads ``s.k[0]`` and ``s.m[0]`` by field name) and the arrays whose sizes vary from
    one participant to another."""

    k: np.recarray  # (1,) PlannerConstants
    m: np.recarray  # (1,) PlanMemory
    steps: np.ndarray  # (capacity, 2) int64 the task plan: kind, goal
    eye: np.ndarray  # (visual delay + 1, EYE_ROW) delay ring
    proprio: np.ndarray  # (proprioceptive delay + 1, PROPRIO_ROW) delay ring
    lag: np.ndarray  # (bipedal lag + 1, 3) delay ring
    slip: np.ndarray  # (slip window + 1, 1) delay ring
    leg_noise: np.ndarray  # (plan_every, 2, 2, 5) the legs' normals for this period

    @property
    def memory(self):
        """The memory record (``numpy.record``: fields by attribute)."""
        return self.m[0]


# ------------------------------------------------------------------ construction


def _ring_rows(delay_s: float, dt_s: float) -> int:
    """Rows of the ring of a pure delay of ``delay_s`` sampled every ``dt_s``."""
    return max(0, int(round(delay_s / dt_s))) + 1


def planner_constants(pp, trained, plan_every: int) -> PlannerConstants:
    """The constants of participant ``pp`` (:class:`ParticipantParams`) trained on the
    strategy ``trained`` (:class:`~fourarm.params.Params`)."""
    from fourarm.control.telefunction import pose_map_coordinated, pose_map_uncoordinated

    dt = plan_every * trained.timing.control_dt_s
    m, sim, tu = trained.mapping, trained.sim, pp.tuning
    Yu, Yc = pose_map_uncoordinated(m), pose_map_coordinated(m)
    xo = np.array(trained.arm.attractor_offset_m, dtype=float)
    half = 0.5 * sim.rest_palm_separation_m
    a = math.exp(-dt / tu.visual_noise_correlation_s)
    rad = math.radians
    return PlannerConstants(
        dt_s=dt, half_size_m=np.array(sim.object_half_size_m, dtype=float),
        front_m=np.array(sim.front_position_m, dtype=float),
        scale_xy_m=np.array(sim.scale_xy_m, dtype=float),
        final_xy_m=np.array(sim.final_xy_m, dtype=float), table_z_m=sim.table_height_m,
        scale_top_m=sim.table_height_m + 2 * SCALE_HALF_M[2], attractor_offset_m=xo,
        rest_m=np.array((xo + (0, half, 0), xo - (0, half, 0))),
        min_z_m=trained.arm.min_height_m,
        map_x_per_foot_y=Yu[0, 1], map_y_per_foot_x=Yu[1, 0], map_z_per_pitch=Yu[2, 2],
        map_omega_per_roll=Yu[3, 3], cmap_x_per_foot_y=Yc[0, 1], cmap_y_per_foot_x=Yc[1, 0],
        cmap_z_per_pitch=Yc[2, 2], cmap_squeeze_per_yaw=Yc[3, 4],
        roll_deadzone_rad=rad(m.roll_deadzone_deg), yaw_deadzone_rad=rad(m.yaw_deadzone_deg),
        squeeze_speed_max_m_s=m.robot_range_squeeze_m_s,
        centre_limit=(np.array(trained.platform.joint_limit) * tu.centre_limit_fraction)[:3],
        coordinates_after_grasp=bool(trained.coordination_assistance),
        mapping_foot=1 if trained.coordination.dominant_foot == "right" else 0,
        dominant_leg=1 if pp.dominant_leg == "right" else 0,
        yaw_range_rad=rad(pp.yaw_range_deg), skill=pp.skill, fitts_a_s=pp.fitts_a_s,
        fitts_b_s_per_bit=pp.fitts_b_s_per_bit, reaction_time_s=pp.reaction_time_s,
        persistence_s=pp.persistence_s, screw_time_min_s=pp.screw_time_s[0],
        screw_time_max_s=pp.screw_time_s[1], screw_torque_nm=pp.screw_torque_nm,
        screw_push_n=pp.screw_push_n, vision_ar_a=a,
        vision_ar_c=math.sqrt(1 - a * a) * tu.visual_noise_m,
        slip_filter_a=1.0 - math.exp(-dt / tu.slip_filter_s),
        grasp_clearance_m=tu.grasp_clearance_m,
        grasp_approach_x_max_m=tu.grasp_approach_x_max_m,
        grasp_squeeze_start_m=tu.grasp_squeeze_start_m,
        grasp_above_centre_m=tu.grasp_above_centre_m, grasp_touch_gap_m=tu.grasp_touch_gap_m,
        grasp_touch_timeout_s=tu.grasp_touch_timeout_s, grasp_touch_aim_m=tu.grasp_touch_aim_m,
        grasp_felt_threshold_n=tu.grasp_felt_threshold_n,
        grasp_felt_duration_s=tu.grasp_felt_duration_s,
        grasp_squeeze_wait_s=tu.grasp_squeeze_wait_s,
        grasp_squeeze_rate_m_s=tu.grasp_squeeze_rate_m_s, squeeze_max_m=tu.squeeze_max_m,
        squeeze_min_m=tu.squeeze_min_m,
        squeeze_yaw_max_rad=tu.squeeze_yaw_max_ranges * rad(pp.yaw_range_deg),
        released_close_rate_rad_s=rad(tu.released_close_rate_deg_s),
        released_alarm_rate_rad_s=rad(tu.released_alarm_rate_deg_s),
        slip_window_s=tu.slip_window_s, slip_rate_threshold_m_s=tu.slip_rate_threshold_m_s,
        slip_squeeze_rate_m_s=tu.slip_squeeze_rate_m_s,
        slip_yaw_rate_rad_s=rad(tu.slip_yaw_rate_deg_s),
        relax_squeeze_rate_m_s=tu.relax_squeeze_rate_m_s,
        relax_yaw_rate_rad_s=rad(tu.relax_yaw_rate_deg_s), carry_lift_m=tu.carry_lift_m,
        carry_far_m=tu.carry_far_m, carry_support_margin_m=tu.carry_support_margin_m,
        move_extra_s=tu.move_extra_s, carry_replan_tolerance_m=tu.carry_replan_tolerance_m,
        carry_arrival_tolerance_m=tu.carry_arrival_tolerance_m,
        carry_settle_s=tu.carry_settle_s, place_above_m=tu.place_above_m,
        place_clearance_m=tu.place_clearance_m,
        screw_angle_tolerance_rad=rad(tu.screw_angle_tolerance_deg),
        screw_roll_gain_per_s=tu.screw_roll_gain_per_s,
        screw_roll_rate_max_rad_s=tu.screw_roll_rate_max_rad_s,
        screw_anticipation_squeeze_m=tu.screw_anticipation_squeeze_m,
        screw_anticipation_yaw_rad=rad(tu.screw_anticipation_yaw_deg),
        screw_key_frequency_hz=tu.screw_key_frequency_hz, release_open_m=tu.release_open_m,
        release_open_rate_m_s=tu.release_open_rate_m_s,
        release_open_delay_s=tu.release_open_delay_s,
        release_open_max_m=tu.release_open_max_m, release_gap_m=tu.release_gap_m,
        lost_gap_m=tu.lost_gap_m, lost_drop_m=tu.lost_drop_m, stall_s=tu.stall_s,
        stall_move_m=tu.stall_move_m, open_centre_margin_m=tu.open_centre_margin_m,
        weigh_reading_kg=tu.weigh_reading_kg, weigh_stable_s=tu.weigh_stable_s,
        rest_tolerance_m=tu.rest_tolerance_m,
        coordinated_gain_per_skill=tu.coordinated_gain_per_skill,
        lead_limit_m=tu.lead_limit_m, correction_gain_per_skill=tu.correction_gain_per_skill,
        correction_max_m=tu.correction_max_m, sideways_m=tu.sideways_m,
        fitts_target_width_m=tu.fitts_target_width_m, move_time_factor=tu.move_time_factor,
        screw_rad=np.radians(np.array(SCREW_ANGLES_DEG, dtype=float)))


def new_plan_state(pp, trained, plan_every: int, max_plans: int) -> PlanState:
    """The planning layer before its first update; room for the steps a trial of
    ``max_plans`` updates can insert (at most two per update)."""
    k = planner_constants(pp, trained, plan_every)
    steps = np.zeros((len(STEPS) + 2 * max_plans + 2, 2), dtype=np.int64)
    for i, (kind, goal) in enumerate(STEPS):
        steps[i] = KINDS.index(kind), GOALS.index(goal)
    dt = k.dt_s
    z = np.zeros
    memory = PlanMemory(
        n_steps=len(STEPS), step=0, done=False, tick=0, step_t0_s=0.0, wait_until_s=0.0,
        stage=S_APPROACH, stage_t0_s=0.0, squeeze_m=k.grasp_squeeze_start_m,
        squeeze_yaw_rad=0.0, contact_s=0.0, stable_s=0.0, screw_k=0, screws_done=0,
        screw_left_s=0.0, mode_switches=0, last_mode=M_INDIVIDUAL, has_t_switch=False,
        t_switch_s=0.0, has_slip=False, slip_rel_m=0.0, slip_rate_m_s=0.0,
        extent_y_m=k.half_size_m[1], has_obj_move=False, obj_move=z(MOVE_SIZE),
        has_palm_moves=False, palm_moves=z((2, MOVE_SIZE)), has_final_goal=False,
        final_goal=z(3), anchor=z(3), via=z((2, 3)), correction=z((2, 3)), vis_err=z((3, 3)),
        has_centre=False, centre_xi=z(5), centre_xi0=z(5), palms_centre0=z(3),
        has_nd_anchor=False, nd_anchor=z(5), xi_eq=z((2, 5)), hand=z(6), opening=False,
        progress_t_s=0.0, progress_obj=z(3), progress_step=0, progress_screws=0,
        progress_mode=M_INDIVIDUAL, progress_stage=S_APPROACH, retries=0, eye_n=0,
        proprio_n=0, lag_n=0, slip_n=0)
    return PlanState(
        k=as_record(k), m=as_record(memory), steps=steps,
        eye=z((_ring_rows(pp.visual_delay_s, dt), EYE_ROW)),
        proprio=z((_ring_rows(pp.proprio_delay_s, dt), PROPRIO_ROW)),
        lag=z((_ring_rows(pp.bipedal_lag_s, dt), 3)),
        slip=z((_ring_rows(pp.tuning.slip_window_s, dt), 1)),
        leg_noise=z((plan_every, 2, 2, 5)))


# ------------------------------------------------------------------ small helpers


@jit
def _push(ring, n, values):
    """A pure delay line: store ``values`` (1-D) as the ``n``-th push (0-based) into the ring,
    return the row of the delayed value (the first value until the ring is full). The caller
    counts the pushes."""
    cap = ring.shape[0]
    copy1(ring[n % cap], values)
    oldest = n - (cap - 1) if n >= cap - 1 else 0
    return oldest % cap


@jit
def _norm3(a0, a1, a2):
    return math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)


@jit
def _move_at(move, t, out):
    """Where the move ``move`` (a MOVE row) is at time ``t`` (into ``out`` (3,))."""
    if move[MOVE_DURATION] <= 0:
        for r in range(3):
            out[r] = move[MOVE_XF + r]
        return
    s = minimum_jerk_fraction(t - move[MOVE_T0], move[MOVE_DURATION])
    for r in range(3):
        out[r] = move[MOVE_X0 + r] + (move[MOVE_XF + r] - move[MOVE_X0 + r]) * s


@jit
def _move_set(move, x0, xf, t0, dur):
    for r in range(3):
        move[MOVE_X0 + r] = x0[r]
        move[MOVE_XF + r] = xf[r]
    move[MOVE_T0] = t0
    move[MOVE_DURATION] = dur


@jit
def _move_done(move, t):
    return t >= move[MOVE_T0] + move[MOVE_DURATION]


@jit
def _move_time(k, distance):
    """A move's duration: ``move_time_factor`` Fitts times (MacKenzie 1992) for a target of
    ``fitts_target_width_m``, MT = a + b log2(A / W + 1)."""
    return fitts_time(distance, k.fitts_target_width_m, k.fitts_a_s,
                      k.fitts_b_s_per_bit) * k.move_time_factor


@jit
def _current(s):
    """(kind, goal) of the current step (the last one once done)."""
    st = s.m[0]
    i = min(st.step, st.n_steps - 1)
    return s.steps[i, 0], s.steps[i, 1]


@jit
def _insert_step(s, kind, goal):
    """Insert the step (kind, goal) before the current one, which it becomes."""
    st = s.m[0]
    steps = s.steps
    n, at = st.n_steps, st.step
    if n >= steps.shape[0]:
        raise IndexError("planner: the step list is full")
    for i in range(n, at, -1):
        steps[i, 0], steps[i, 1] = steps[i - 1, 0], steps[i - 1, 1]
    steps[at, 0], steps[at, 1] = kind, goal
    st.n_steps = n + 1


@jit
def _advance(s, t):
    """On to the next step, planned afresh from what is seen, after a reaction time."""
    st = s.m[0]
    fill2(st.correction, 0.0)
    st.step += 1
    st.step_t0_s = t
    st.wait_until_s = t + s.k[0].reaction_time_s
    st.has_obj_move = False
    st.has_final_goal = False
    st.has_palm_moves = False
    st.stable_s = 0.0
    st.contact_s = 0.0
    st.retries = 0
    st.opening = False
    if st.step >= st.n_steps:
        st.done = True


@jit
def _gaps(s, palms, obj):
    """Seen gaps between each palm and the object along y (its extent along y from the seen
    orientation: a box turned on the table is wider than its grasp faces)."""
    st = s.m[0]
    ext = st.extent_y_m
    return palms[0, 1] - (obj[1] + ext), (obj[1] - ext) - palms[1, 1]


@jit
def _lost(s, palms, obj):
    """Seen: the object is no longer between the palms (it fell or was left behind)."""
    k = s.k[0]
    gl, gr = _gaps(s, palms, obj)
    return gl > k.lost_gap_m or gr > k.lost_gap_m or \
        obj[2] - (palms[0, 2] + palms[1, 2]) / 2 < -k.lost_drop_m


@jit
def _grip_targets(s, centre, out):
    """The palms' targets around ``centre``, ``squeeze_m`` inside the faces."""
    st = s.m[0]
    g = s.k[0].half_size_m[1] - st.squeeze_m
    for r in range(3):
        out[0, r] = centre[r]
        out[1, r] = centre[r]
    out[0, 1] = centre[1] + g
    out[1, 1] = centre[1] - g


@jit
def _hold_targets(s, palms, out):
    st = s.m[0]
    if not st.has_obj_move:
        copy2(out, palms)
    else:
        _grip_targets(s, st.obj_move[MOVE_XF:MOVE_XF + 3], out)


@jit
def _goal(s, goal, obj, out):
    """Where the object must go for the step's goal."""
    k = s.k[0]
    if goal == G_FRONT:
        copy1(out, k.front_m)
    elif goal == G_SCALE_ABOVE or goal == G_SCALE or goal == G_FINAL_ABOVE or \
            goal == G_FINAL:
        if goal == G_SCALE_ABOVE or goal == G_SCALE:
            out[0], out[1] = k.scale_xy_m[0], k.scale_xy_m[1]
            rest_z = k.scale_top_m + k.half_size_m[2]
        else:
            out[0], out[1] = k.final_xy_m[0], k.final_xy_m[1]
            rest_z = k.table_z_m + k.half_size_m[2]
        above = goal == G_SCALE_ABOVE or goal == G_FINAL_ABOVE
        out[2] = rest_z + (k.place_above_m if above else k.place_clearance_m)
    else:
        copy1(out, obj)


@jit
def _update_slip(s, palms, obj):
    """Seen slip: the object's height relative to the palms, low-passed, over the slip
    window; squeeze harder while it slips, relax slowly while it is stable."""
    st = s.m[0]
    k = s.k[0]
    rel = obj[2] - (palms[0, 2] + palms[1, 2]) / 2
    if not st.has_slip:
        st.slip_rel_m = rel
        st.has_slip = True
    else:
        st.slip_rel_m = st.slip_rel_m + k.slip_filter_a * (rel - st.slip_rel_m)
    value = np.empty(1)
    value[0] = st.slip_rel_m
    row = _push(s.slip, st.slip_n, value)
    st.slip_n += 1
    st.slip_rate_m_s = (st.slip_rel_m - s.slip[row, 0]) / k.slip_window_s
    kind = _current(s)[0]
    holding = (kind == K_CARRY or kind == K_SCREWS) and st.has_obj_move
    dt = k.dt_s
    if holding and st.slip_rate_m_s < -k.slip_rate_threshold_m_s:
        st.squeeze_m = min(st.squeeze_m + k.slip_squeeze_rate_m_s * dt, k.squeeze_max_m)
        st.squeeze_yaw_rad = min(st.squeeze_yaw_rad + k.slip_yaw_rate_rad_s * dt,
                                   k.squeeze_yaw_max_rad)
    elif holding:  # effort economy
        st.squeeze_m = max(st.squeeze_m - k.relax_squeeze_rate_m_s * dt, k.squeeze_min_m)
        st.squeeze_yaw_rad = max(st.squeeze_yaw_rad - k.relax_yaw_rate_rad_s * dt, 0.0)


# ------------------------------------------------------------------ the sub-tasks


@jit
def _do_grasp(s, t, palms, obj, coordinated, mode, felt_l, felt_r, targets):
    """Approach around the object, touch both faces, then squeeze until the grasp is felt
    (individual mapping: both feet pushed outward) or shown (coordinated). Under the
    coordinated mapping (after a lost grasp: coordinated or released shown), close with yaw
    while the object is still seen between the palms; once it is seen out of them (or no
    progress is made) open with yaw until the display shows fetching, fetch, and approach
    again from where it now lies. Returns True while opening with yaw."""
    st = s.m[0]
    k = s.k[0]
    dt, h1 = k.dt_s, k.half_size_m[1]
    if coordinated:
        st.has_palm_moves = False  # the next approach is planned afresh from what is seen
        copy2(targets, palms)
        if st.opening or _lost(s, palms, obj):
            st.opening = True
            return True
        if mode == M_RELEASED:
            st.squeeze_yaw_rad = min(st.squeeze_yaw_rad + k.released_close_rate_rad_s * dt,
                                     k.squeeze_yaw_max_rad)
        else:  # coordinated shown, the object between the palms: grasped
            _advance(s, t)
        return False
    st.opening = False
    if mode == M_FETCHING:  # the robots wait for the feet (eq. 8 attractors on the palms)
        st.has_palm_moves = False
        copy2(targets, palms)
        return False
    pre = np.empty((2, 3))
    for r in range(3):
        pre[0, r] = obj[r]
        pre[1, r] = obj[r]
    pre[0, 1] = obj[1] + (h1 + k.grasp_clearance_m)
    pre[1, 1] = obj[1] - (h1 + k.grasp_clearance_m)
    pre[0, 2] = pre[1, 2] = max(obj[2], k.min_z_m)
    if not st.has_palm_moves:  # first open sideways in front of the object, then around
        for i in range(2):
            st.via[i, 0] = min(palms[i, 0], k.grasp_approach_x_max_m)
            st.via[i, 1] = pre[i, 1]
            st.via[i, 2] = palms[i, 2]
            via = st.via[i]
            d = _norm3(via[0] - palms[i, 0], via[1] - palms[i, 1], via[2] - palms[i, 2]) + \
                _norm3(pre[i, 0] - via[0], pre[i, 1] - via[1], pre[i, 2] - via[2])
            _move_set(st.palm_moves[i], palms[i], pre[i], t, _move_time(k, d))
        st.has_palm_moves = True
        st.stage = S_APPROACH
        st.squeeze_m = max(st.squeeze_m, k.grasp_squeeze_start_m)
    if st.stage == S_APPROACH:
        if _move_done(st.palm_moves[0], t) and _move_done(st.palm_moves[1], t):
            st.stage, st.stage_t0_s = S_TOUCH, t
            copy1(st.anchor, obj)
            st.anchor[2] = max(obj[2] + k.grasp_above_centre_m, k.min_z_m)
        for i in range(2):
            move = st.palm_moves[i]
            dur = move[MOVE_DURATION]
            sp = min(max((t - move[MOVE_T0]) / dur, 0.0), 1.0)
            if sp < 1.0:  # two minimum-jerk halves: x0 -> via -> xf
                m = minimum_jerk_fraction((sp % 0.5) * dur - 0.0, 0.5 * dur)
                for r in range(3):
                    a = move[MOVE_X0 + r] if sp < 0.5 else st.via[i, r]
                    b = st.via[i, r] if sp < 0.5 else move[MOVE_XF + r]
                    targets[i, r] = a + (b - a) * m
            else:
                for r in range(3):
                    targets[i, r] = move[MOVE_XF + r]
        return False
    gl, gr = _gaps(s, palms, obj)
    if st.stage == S_TOUCH:
        if (gl < k.grasp_touch_gap_m and gr < k.grasp_touch_gap_m) or \
                t - st.stage_t0_s > k.grasp_touch_timeout_s:
            st.stage, st.stage_t0_s = S_SQUEEZE, t
        g = h1 + k.grasp_touch_aim_m
        for r in range(3):
            targets[0, r] = st.anchor[r]
            targets[1, r] = st.anchor[r]
        targets[0, 1] = st.anchor[1] + g
        targets[1, 1] = st.anchor[1] - g
        return False
    _grip_targets(s, st.anchor, targets)
    if felt_l > k.grasp_felt_threshold_n and felt_r > k.grasp_felt_threshold_n:
        st.contact_s = st.contact_s + dt
    if st.contact_s > k.grasp_felt_duration_s and not k.coordinates_after_grasp:
        _advance(s, t)
    elif t - st.stage_t0_s > k.grasp_squeeze_wait_s:
        st.squeeze_m = min(st.squeeze_m + k.grasp_squeeze_rate_m_s * dt, k.squeeze_max_m)
    return False


@jit
def _do_carry(s, t, palms, obj, goal_code, targets):
    """Carry the object to the step's goal: from a support, lift first, then move across (how
    people carry); done after settling at the goal."""
    st = s.m[0]
    k = s.k[0]
    goal = np.empty(3)
    _goal(s, goal_code, obj, goal)
    if _lost(s, palms, obj):
        _insert_step(s, K_GRASP, G_HERE)
        st.step_t0_s = t
        st.has_palm_moves = False
        st.has_obj_move = False
        fill2(st.correction, 0.0)
        copy2(targets, palms)
        return
    far = math.sqrt((goal[0] - obj[0]) ** 2 + (goal[1] - obj[1]) ** 2) > k.carry_far_m
    move = st.obj_move
    fg = st.final_goal
    if not st.has_obj_move or not st.has_final_goal or \
            _norm3(fg[0] - goal[0], fg[1] - goal[1], fg[2] - goal[2]) > 1e-6:
        copy1(fg, goal)
        st.has_final_goal = True
        first = np.empty(3)
        if far and obj[2] < goal[2] + k.carry_support_margin_m:
            first[0], first[1], first[2] = obj[0] + 0.0, obj[1] + 0.0, obj[2] + k.carry_lift_m
        else:
            copy1(first, goal)
        d = _norm3(first[0] - obj[0], first[1] - obj[1], first[2] - obj[2])
        _move_set(move, obj, first, t, _move_time(k, d) + k.move_extra_s)
        st.has_obj_move = True
    elif _move_done(move, t) and _norm3(move[3] - goal[0], move[4] - goal[1],
                                        move[5] - goal[2]) > 1e-6 and \
            _norm3(obj[0] - move[3], obj[1] - move[4], obj[2] - move[5]) < \
            k.carry_replan_tolerance_m:
        d = _norm3(goal[0] - obj[0], goal[1] - obj[1], goal[2] - obj[2])
        xf = np.empty(3)
        copy1(xf, move[MOVE_XF:MOVE_XF + 3])
        _move_set(move, xf, goal, t, _move_time(k, d) + k.move_extra_s)
    target = np.empty(3)
    _move_at(move, t, target)
    if _move_done(move, t) and _norm3(move[3] - goal[0], move[4] - goal[1],
                                      move[5] - goal[2]) < 1e-6 and \
            _norm3(obj[0] - goal[0], obj[1] - goal[1], obj[2] - goal[2]) < \
            k.carry_arrival_tolerance_m:
        st.stable_s += k.dt_s
        if st.stable_s > k.carry_settle_s:
            _advance(s, t)
            _move_set(move, goal, goal, t, 0.0)
            st.has_obj_move = True
    _grip_targets(s, target, targets)


@jit
def _do_screws(s, rng, t, palms, obj, quat, targets):
    """Hold the object in front; roll it to each screw's angle, then the hands work the screw
    (an alternating key torque about the screw axis and a push in). Returns the roll rate
    (rad/s) the feet command."""
    st = s.m[0]
    k = s.k[0]
    front = k.front_m
    if not st.has_obj_move:
        _move_set(st.obj_move, front, front, t, 0.0)
        st.has_obj_move = True
    _grip_targets(s, front, targets)
    if _lost(s, palms, obj):
        _insert_step(s, K_CARRY, G_FRONT)
        _insert_step(s, K_GRASP, G_HERE)
        st.has_palm_moves = False
        st.has_obj_move = False
        copy2(targets, palms)
        return 0.0
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    angle = math.atan2(2 * (x * z + w * y), 1 - 2 * (x * x + y * y))
    want = k.screw_rad[st.screw_k]
    err = want - angle
    if abs(err) > k.screw_angle_tolerance_rad and st.screw_left_s <= 0:
        lim = k.screw_roll_rate_max_rad_s
        return min(max(k.screw_roll_gain_per_s * err, -lim), lim)  # rotate with roll
    if st.screw_left_s <= 0:
        st.screw_left_s = rng.uniform(k.screw_time_min_s, k.screw_time_max_s)
        # anticipatory grip before a self-generated load (Flanagan & Wing 1993)
        st.squeeze_m = min(st.squeeze_m + k.screw_anticipation_squeeze_m, k.squeeze_max_m)
        st.squeeze_yaw_rad = min(st.squeeze_yaw_rad + k.screw_anticipation_yaw_rad,
                                   k.squeeze_yaw_max_rad)
    ax0, ax2 = math.sin(angle - want), math.cos(angle - want)
    phase = 2 * math.pi * k.screw_key_frequency_hz * t
    torque = k.screw_torque_nm * 0.5 * (1 + math.sin(phase))
    hand = st.hand
    hand[3], hand[4], hand[5] = torque * ax0, torque * 0.0, torque * ax2
    push = -k.screw_push_n
    hand[0], hand[1], hand[2] = push * ax0, push * 0.0, push * ax2
    st.screw_left_s -= k.dt_s
    if st.screw_left_s <= 0:
        st.screws_done += 1
        st.screw_k += 1
        st.screw_left_s = 0.0
        if st.screw_k >= k.screw_rad.shape[0]:
            _advance(s, t)
    return 0.0


@jit
def _do_release(s, t, palms, obj, mode, targets):
    """Open the grasp: coordinated, by opening with yaw (returns True); individual, by moving
    both palms outward, further while they do not come off."""
    st = s.m[0]
    k = s.k[0]
    gl, gr = _gaps(s, palms, obj)
    if (mode == M_COORDINATED or mode == M_RELEASED) and k.coordinates_after_grasp:
        _hold_targets(s, palms, targets)
        return True
    if mode == M_FETCHING:
        copy2(targets, palms)
        return False
    wide = k.half_size_m[1] + min(k.release_open_m + k.release_open_rate_m_s * max(
        t - st.step_t0_s - k.release_open_delay_s, 0.0), k.release_open_max_m)
    for i in range(2):
        targets[i, 0] = obj[0] + 0.0
        targets[i, 2] = palms[i, 2]
    targets[0, 1] = obj[1] + wide
    targets[1, 1] = obj[1] - wide
    if gl > k.release_gap_m and gr > k.release_gap_m:
        _advance(s, t)
    return False


@jit
def _no_progress(s, t, obj, mode):
    """True when no progress has been seen for ``stall_s``: progress is a step or a screw
    done, a change of the mode shown or of the grasp's stage (approach, touch, squeeze), the
    object seen to move more than ``stall_move_m``, the hands at work on a screw, or a
    reaction time running."""
    st = s.m[0]
    k = s.k[0]
    po = st.progress_obj
    if st.step != st.progress_step or st.screws_done != st.progress_screws or \
            mode != st.progress_mode or st.stage != st.progress_stage or \
            st.screw_left_s > 0 or t < st.wait_until_s or \
            st.done or _norm3(obj[0] - po[0], obj[1] - po[1], obj[2] - po[2]) > k.stall_move_m:
        st.progress_t_s = t
        copy1(po, obj)
        st.progress_step, st.progress_screws, st.progress_mode = st.step, st.screws_done, mode
        st.progress_stage = st.stage
        return False
    return t - st.progress_t_s > k.stall_s


@jit
def _try_another_way(s, t, obj, coordinated):
    """No progress in a grasp: release coordination (open with yaw) or open and approach
    again. In a carry: first plan the move afresh from where the object is (and, coordinated,
    from where the foot is felt now); the next time, if the object rests on a support, put it
    down and grasp it again."""
    st = s.m[0]
    k = s.k[0]
    st.progress_t_s = t
    st.retries += 1
    kind = _current(s)[0]
    if kind == K_GRASP:
        if coordinated:
            st.opening = True
        else:
            st.has_palm_moves = False
            st.squeeze_m = k.grasp_squeeze_start_m
            st.contact_s = 0.0
    elif kind == K_CARRY:
        fill2(st.correction, 0.0)
        st.has_obj_move = False
        st.has_final_goal = False
        st.has_centre = False  # coordinated: take the foot's felt pose and the palms afresh
        # (the lead limit counts from there again)
        supported = obj[2] < k.scale_top_m + k.half_size_m[2] + k.carry_support_margin_m
        if st.retries % 2 == 0 and supported:
            _insert_step(s, K_GRASP, G_HERE)
            st.has_palm_moves = False
            st.opening = coordinated


# ------------------------------------------------------------------ the feet


@jit
def _roll_for(k, rate):
    """The roll that commands the self-rotation rate ``rate`` through the learned map."""
    if rate == 0.0:
        return 0.0
    return math.copysign(k.roll_deadzone_rad + abs(rate) / k.map_omega_per_roll, rate)


@jit
def _feet_for_attractors(k, targets, xi):
    """The feet's poses whose eq. 8 attractors are ``targets`` (2, 3), by the learned map."""
    xo = k.attractor_offset_m
    for i in range(2):
        xi[i, 0] = (targets[i, 1] - xo[1]) / k.map_y_per_foot_x
        xi[i, 1] = (targets[i, 0] - xo[0]) / k.map_x_per_foot_y
        xi[i, 2] = (targets[i, 2] - xo[2]) / k.map_z_per_pitch
        xi[i, 3] = 0.0
        xi[i, 4] = 0.0


@jit
def _sign(v):
    return 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)


@jit
def _coordinated_feet(s, t, palms, obj, roll_rate, open_grasp, pro):
    """Coordinated: the mapping foot j drives the palms' centre (visual correction of the
    object, not pushing on while the robots lag the foot), squeezes with yaw and rolls; the
    other foot keeps moving with it for a while after the switch (§5.1)."""
    st = s.m[0]
    k = s.k[0]
    xi = st.xi_eq
    j = k.mapping_foot
    cx = st.centre_xi
    if not st.has_centre:
        for r in range(5):
            cx[r] = s.proprio[pro, 5 * j + r] if r < 3 else 0.0
        copy1(st.centre_xi0, cx)
        for r in range(3):
            st.palms_centre0[r] = (palms[0, r] + palms[1, r]) / 2
        st.has_centre = True
    centre = np.empty(3)
    for r in range(3):
        centre[r] = (palms[0, r] + palms[1, r]) / 2
    err = np.empty(3)
    if st.opening:  # opening after a lost grasp: keep the palms where they can be fetched
        fill1(err, 0.0)
        reach = abs(k.map_y_per_foot_x) * k.centre_limit[0] - k.open_centre_margin_m
        y0 = k.attractor_offset_m[1]
        err[1] = min(max(centre[1], y0 - reach), y0 + reach) - centre[1]
    elif _current(s)[0] == K_GRASP:  # (re)grasp while coordinated: palms around the object
        for r in range(3):
            err[r] = obj[r] - centre[r]
        err[2] = max(obj[2], k.min_z_m) - centre[2]
    else:
        goal = np.empty(3)
        if st.has_obj_move:
            _move_at(st.obj_move, t, goal)
        else:
            copy1(goal, obj)
        for r in range(3):
            err[r] = goal[r] - obj[r]
    gain = (1.0 + k.coordinated_gain_per_skill * k.skill) * k.dt_s
    step = np.empty(3)
    led = np.empty(3)  # how far the foot has led the palms since the grasp
    c0, p0 = st.centre_xi0, st.palms_centre0
    led[0] = (cx[1] - c0[1]) * k.cmap_x_per_foot_y - (centre[0] - p0[0])
    led[1] = (cx[0] - c0[0]) * k.cmap_y_per_foot_x - (centre[1] - p0[1])
    led[2] = (cx[2] - c0[2]) * k.cmap_z_per_pitch - (centre[2] - p0[2])
    for r in range(3):
        step[r] = gain * err[r]
        if _sign(step[r]) == _sign(led[r]):
            step[r] = step[r] * (1.0 if abs(led[r]) < k.lead_limit_m else 0.0)
    cx[0] += step[1] / k.cmap_y_per_foot_x
    cx[1] += step[0] / k.cmap_x_per_foot_y
    cx[2] += step[2] / k.cmap_z_per_pitch
    for r in range(3):
        lim = k.centre_limit[r]
        cx[r] = min(max(cx[r], -lim), lim)
    fill2(xi, 0.0)
    copy1(xi[j], cx)
    sign = 1.0 if j == 1 else -1.0  # positive squeeze = internal rotation
    if open_grasp:  # open as fast as the mapping allows
        xi[j, 4] = -sign * (k.yaw_deadzone_rad + k.squeeze_speed_max_m_s /
                            k.cmap_squeeze_per_yaw)
    else:
        sq = st.squeeze_yaw_rad
        xi[j, 4] = sign * (k.yaw_deadzone_rad + sq) if sq > 0 else 0.0
    xi[j, 3] = _roll_for(k, roll_rate)
    o = 1 - j
    if not st.has_nd_anchor:
        copy1(st.nd_anchor, cx)
        st.has_nd_anchor = True
    t_sw = st.t_switch_s if (st.has_t_switch and st.t_switch_s != 0.0) else t
    w = math.exp(-(t - t_sw) / max(k.persistence_s, 1e-3))
    for r in range(3):
        xi[o, r] = w * (cx[r] - st.nd_anchor[r])


@jit
def _equilibrium(s, t, targets, palms, obj, coordinated, mode, roll_rate, open_grasp, pro):
    """The feet's neural equilibrium poses into ``st.xi_eq``."""
    st = s.m[0]
    if coordinated:
        _coordinated_feet(s, t, palms, obj, roll_rate, open_grasp, pro)
        return
    k = s.k[0]
    xi = st.xi_eq
    st.has_centre = False
    if mode == M_FETCHING:
        _feet_for_attractors(k, palms, xi)
        return
    err = np.empty((2, 3))
    for i in range(2):
        for r in range(3):
            err[i, r] = targets[i, r] - palms[i, r]
    if st.has_obj_move:
        # holding: correct where the object is (common mode) and the palms' difference;
        # along the grasp axis the palms press into the object on purpose
        at = np.empty(3)
        _move_at(st.obj_move, t, at)
        for r in range(3):
            mean = (err[0, r] + err[1, r]) / 2
            for i in range(2):
                err[i, r] = (err[i, r] - mean) + (at[r] - obj[r])
        for i in range(2):
            err[i, 1] = at[1] - obj[1]
    elif _current(s)[0] == K_GRASP and st.stage != S_APPROACH:
        for i in range(2):
            err[i, 1] = 0.0  # touching / squeezing: pressing along y is intended
    gain = k.correction_gain_per_skill * k.skill * k.dt_s
    goal = np.empty((2, 3))
    lim = k.correction_max_m
    for i in range(2):
        for r in range(3):
            cr = st.correction[i, r] + gain * err[i, r]
            cr = min(max(cr, -lim), lim)
            st.correction[i, r] = cr
            goal[i, r] = targets[i, r] + cr
    dom = k.dominant_leg
    nd = 1 - dom
    row = _push(s.lag, st.lag_n, goal[nd])
    st.lag_n += 1
    if abs(goal[dom, 1] - palms[dom, 1]) > k.sideways_m:  # moving sideways: the other lags
        copy1(goal[nd], s.lag[row])
    _feet_for_attractors(k, goal, xi)
    xi[1, 3] = _roll_for(k, roll_rate)  # mirrored rolls turn both palms the same way (Fig. 7)
    xi[0, 3] = -_roll_for(k, roll_rate)


# ------------------------------------------------------------------ one update


@jit
def plan(s: PlanState, percept: np.ndarray, rng: np.random.Generator,
         leg_rng: np.random.Generator) -> None:
    """One planning update on the percept buffer ``percept``: updates ``st.xi_eq``,
    ``st.hand`` and ``s.leg_noise``; draws from ``rng`` (vision, screws) and ``leg_rng``
    (the legs' noise for the period)."""
    st = s.m[0]
    k = s.k[0]
    t = percept[P_T]
    dt = k.dt_s
    # felt pose and rendered torque reach planning late
    pro = _push(s.proprio, st.proprio_n, percept[P_XI:P_T])
    st.proprio_n += 1
    ln = s.leg_noise
    for a in range(ln.shape[0]):
        for b in range(2):
            for e in range(2):
                for r in range(5):
                    ln[a, b, e, r] = leg_rng.standard_normal()
    # eyes: delayed, with a slowly varying (AR(1)) estimation error
    eye_in = np.empty(EYE_ROW)
    copy1(eye_in[:EYE_ROW - 1], percept[P_PALMS:P_XI])
    eye_in[EYE_ROW - 1] = percept[P_MODE]
    seen = s.eye[_push(s.eye, st.eye_n, eye_in)]
    st.eye_n += 1
    va, vc = k.vision_ar_a, k.vision_ar_c
    for a in range(3):
        for b in range(3):
            st.vis_err[a, b] = va * st.vis_err[a, b] + vc * rng.standard_normal()
    palms = np.empty((2, 3))
    obj = np.empty(3)
    for r in range(3):
        palms[0, r] = seen[r] + st.vis_err[0, r]
        palms[1, r] = seen[3 + r] + st.vis_err[1, r]
        obj[r] = seen[6 + r] + st.vis_err[2, r]
    quat = np.empty(4)
    copy1(quat, seen[9:13])
    scale = seen[13]
    mode = int(seen[14])
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    h = k.half_size_m
    st.extent_y_m = (abs(2 * (x * y + w * z)) * h[0] + abs(1 - 2 * (x * x + z * z)) *
                       h[1] + abs(2 * (y * z - w * x)) * h[2])
    if mode != st.last_mode:
        st.mode_switches += 1
        if mode == M_COORDINATED and st.last_mode == M_INDIVIDUAL:
            st.t_switch_s, st.has_t_switch = t, True
            st.has_nd_anchor = False
        st.last_mode = mode
    coordinated = (mode == M_COORDINATED or mode == M_RELEASED) and k.coordinates_after_grasp
    _update_slip(s, palms, obj)
    if mode == M_RELEASED and _current(s)[0] != K_RELEASE and not st.opening and \
            not _lost(s, palms, obj):
        # the display shows the grasp lost while I meant to hold it, and I still see it
        # between the palms: close with yaw
        st.squeeze_yaw_rad = min(st.squeeze_yaw_rad + k.released_alarm_rate_rad_s * dt,
                                   k.squeeze_yaw_max_rad)
    if _no_progress(s, t, obj, mode):
        _try_another_way(s, t, obj, coordinated)
    kind, goal = _current(s)
    fill1(st.hand, 0.0)
    roll_rate = 0.0
    open_grasp = False
    targets = np.empty((2, 3))
    if st.done or t < st.wait_until_s:
        _hold_targets(s, palms, targets)
    elif kind == K_GRASP:
        felt_l = -s.proprio[pro, FELT_TAU_LEFT_X]  # outward push on each foot
        felt_r = s.proprio[pro, FELT_TAU_RIGHT_X]
        open_grasp = _do_grasp(s, t, palms, obj, coordinated, mode, felt_l, felt_r, targets)
    elif kind == K_CARRY:
        _do_carry(s, t, palms, obj, goal, targets)
    elif kind == K_SCREWS:
        roll_rate = _do_screws(s, rng, t, palms, obj, quat, targets)
    elif kind == K_RELEASE:
        open_grasp = _do_release(s, t, palms, obj, mode, targets)
    elif kind == K_WEIGH:
        _hold_targets(s, palms, targets)
        st.stable_s = st.stable_s + dt if abs(scale - 0.0) > k.weigh_reading_kg else 0.0
        if st.stable_s > k.weigh_stable_s:
            _advance(s, t)
    else:  # rest
        far = 0.0
        for i in range(2):
            for r in range(3):
                targets[i, r] = k.rest_m[i, r]
            far = max(far, _norm3(palms[i, 0] - targets[i, 0], palms[i, 1] - targets[i, 1],
                                  palms[i, 2] - targets[i, 2]))
        if far < k.rest_tolerance_m:
            _advance(s, t)
    _equilibrium(s, t, targets, palms, obj, coordinated, mode, roll_rate, open_grasp, pro)
