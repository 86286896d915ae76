"""The one closed loop: ports -> strategy -> ports, the operator's feet and hands, the log.

Each control tick (200 Hz) has two halves, both compiled (:mod:`fourarm.jit`):

- :func:`control_half`: read both arms and both platforms through their ports
  (:mod:`fourarm.sim.devices`), step the strategy (:func:`fourarm.strategies.tick.tick`), write
  the joint and platform torques back through the ports, and write what the operator can
  perceive into the percept buffer;
- :func:`physics_half`: apply the operator's foot forces and hands' wrench, log one row, and
  advance ``substeps`` physics steps with the controls held (zero-order hold, as on the real
  200 Hz node).

The operator acts between the two halves of a tick. :class:`ClosedLoop` is the Python object
over one :class:`LoopState`: its log, mode, telemetry and strategy state are views of that
state, never copies. Its :meth:`ClosedLoop.advance` calls any operator's ``act`` once per tick;
a trial (``fourarm.trial``) may instead drive the loop with a compiled operator
(``ClosedLoop.driver``), calling the same two halves.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fourarm.control.spatial import copy2
from fourarm.jit import jit, jit_inline, specialized
from fourarm.params.geometry import rest_palm_positions
from fourarm.params.model import Params
from fourarm.percept import (
    N_P,
    P_MODE,
    P_OBJ,
    P_PALMS,
    P_QUAT,
    P_SCALE,
    P_T,
    P_TAU,
    P_XI,
    P_XID,
    Operator,
    Percept,
    percept_from_buffer,
)
from fourarm.sim import devices, network
from fourarm.sim import log_schema as L
from fourarm.sim.devices import TwinArrays
from fourarm.sim.ik import solve_palm_pose
from fourarm.sim.network import NetState, net_state
from fourarm.sim.twin import DigitalTwin
from fourarm.strategies import SharedControl, StrategyState, Telemetry, passivity
from fourarm.strategies.safety import REASONS, fault_text
from fourarm.strategies.shared_control import telemetry
from fourarm.strategies.state import (
    COORDINATED,
    MODE_NAMES,
    RELEASED,
    empty_output,
    empty_sensed,
    record_array,
)
from fourarm.strategies.tick import tick

SIDE_NAMES = L.SIDES
__all__ = ["ClosedLoop", "LoopState", "Operator", "Percept", "TrialLog"]


class LoopState(NamedTuple):
    """The whole state of one closed loop (arrays are updated in place)."""

    twin: TwinArrays  # the devices (views of mjData and their own state)
    k: np.ndarray  # (1,) StrategyConstants record
    s: np.ndarray  # (1,) StrategyState record: the strategy's memory
    x: np.ndarray  # (1,) Sensed record: this tick's readings
    out: np.ndarray  # (1,) TickOutput record: this tick's command and telemetry
    joints_rad: np.ndarray  # (2, 7) this tick's joint angles (a view of x's readings)
    foot: np.ndarray  # (2, 5) the operator's foot forces of this tick
    hand: np.ndarray  # (6,) the hands' force and torque on the object
    screws_done: np.ndarray  # (1,) as the operator reports it (logged)
    uses_hands: bool  # the operator has hands (and the scene an object)
    control_dt_s: float
    log: np.ndarray  # (n_ticks, N_COLUMNS), columns of ``fourarm.sim.log_schema``
    log_mode: np.ndarray  # (n_ticks,) int64 mode codes
    log_n: np.ndarray  # (1,) int64 rows written
    percept: np.ndarray  # (N_P,) what the operator perceives (``fourarm.percept`` layout)
    inputs: np.ndarray  # (rows, nu + 6) ctrl and object wrench per tick, where recorded
    ft_noise: np.ndarray  # (2, 3) this tick's F/T noise (standard normals)
    net: NetState  # the network to the platforms and the platforms' tanks (issue 16)


@jit
def draw_ft_noise(ls: LoopState, rng: np.random.Generator) -> None:
    """This tick's sensor draws from the twin's stream, only where the sensor model has them:
    six standard normals of F/T noise, and whether each platform message is lost (an
    injected fault)."""
    dv = ls.twin.dev[0]
    if dv.ft_noise_std_n > 0:
        noise = ls.ft_noise
        for i in range(2):
            for r in range(3):
                noise[i, r] = rng.standard_normal()
    if dv.platform_drop_probability > 0:
        for i in range(2):
            dv.platform_dropped[i] = rng.random() < dv.platform_drop_probability


@jit
def write_percept(ls: LoopState) -> None:
    """What the operator perceives now: palms and object (seen), the scale display, the
    platforms (felt) and their motors' torque on the feet, the time and the mode display."""
    b, tw, x = ls.percept, ls.twin, ls.x[0]
    pos, xi, xi_dot = x.palm_position_m, ls.net.xi, ls.net.xi_dot  # the feet feel their own
    tau_m = ls.net.got_tau  # platforms, and the torque the motors apply
    xpos, xquat = tw.xpos, tw.xquat
    dv = tw.dev[0]
    obj = dv.object_body
    for i in range(2):
        for r in range(3):
            b[P_PALMS + 3 * i + r] = pos[i, r]
        for r in range(5):
            b[P_XI + 5 * i + r] = xi[i, r]
            b[P_XID + 5 * i + r] = xi_dot[i, r]
            b[P_TAU + 5 * i + r] = tau_m[i, r]
    for r in range(3):
        b[P_OBJ + r] = xpos[obj, r] if obj >= 0 else np.nan
    for r in range(4):
        b[P_QUAT + r] = xquat[obj, r] if obj >= 0 else (1.0 if r == 0 else 0.0)
    b[P_SCALE] = dv.scale_display_kg
    b[P_T] = devices.trial_time_s(tw)
    b[P_MODE] = ls.s[0].mode


@jit_inline
def sense_half(ls: LoopState, rng: np.random.Generator) -> None:
    """The devices' half before the strategy: ports read (each sample stamped with the trial
    time it was taken), then the platform messages over the network
    (:mod:`fourarm.sim.network`; none by default) into ``ls.x``, with the energy the
    platforms' tanks sent. The F/T noise of the tick is ``ls.ft_noise``."""
    tw, x, joints, net = ls.twin, ls.x[0], ls.joints_rad, ls.net
    x.t_s = devices.trial_time_s(tw)
    for i in range(2):
        devices.read_arm(tw, i, ls.ft_noise[i], x, joints)
    devices.read_platforms(tw, x)
    copy2(net.xi, x.xi)  # the platforms' own state
    copy2(net.xi_dot, x.xi_dot)
    if net.enabled:
        stamps = x.sample_t_s[2:4].copy()
        network.send_up(net, stamps, rng)
        network.deliver_up(net, x.xi, x.xi_dot, stamps, x.energy_in_j)
        x.sample_t_s[2] = stamps[0]
        x.sample_t_s[3] = stamps[1]
    else:
        x.energy_in_j[0] = net.energy_up[0]  # sent by the platforms' tanks last tick
        x.energy_in_j[1] = net.energy_up[1]


@jit_inline
def act_half(ls: LoopState, rng: np.random.Generator) -> None:
    """The devices' half after the strategy, from the command in ``ls.out`` (wrench,
    platform torques, the robots' energy packets): the platform commands over the network,
    the platforms' tanks (:func:`fourarm.strategies.passivity.platform_side`), joint and
    platform torques written; then the percept."""
    tw, out, joints, net = ls.twin, ls.out[0], ls.joints_rad, ls.net
    k = ls.k[0]
    tau_m = out.platform_torque_command
    if net.enabled:
        network.send_down(net, tau_m, out.energy_out_j, rng)
        network.deliver_down(net)
    else:
        copy2(net.got_tau, tau_m)
        net.energy_down[0] = out.energy_out_j[0]
        net.energy_down[1] = out.energy_out_j[1]
    if k.energy_tanks:
        passivity.platform_side(k, net.tank_j, net.energy_down, net.xi_dot, net.got_tau,
                                ls.control_dt_s, net.tank_scale, net.port_power_w,
                                net.energy_up)
    force, torque = out.force_control_n, out.torque_control_nm
    for i in range(2):
        devices.command_arm(tw, i, force[i], torque[i], joints)
    for i in range(2):
        devices.command_platform(tw, i, net.xi[i], net.got_tau[i])
    net.tick[0] += 1
    write_percept(ls)


@jit
def control_half(ls: LoopState, rng: np.random.Generator) -> None:
    """:func:`sense_half` -> strategy tick (or hold, or safe stop) -> :func:`act_half`. Over
    the bridge (:mod:`fourarm.bridge`) the stand-in runs the two halves and the controller
    the tick, with the messages between them."""
    sense_half(ls, rng)
    tick(ls.k[0], ls.s[0], ls.x[0], ls.control_dt_s, ls.out[0])
    act_half(ls, rng)


@jit_inline
def write_control_columns(row: np.ndarray, x, out, s) -> None:
    """The columns of one log row that the controller knows (``fourarm.sim.log_schema``,
    all but ``DEVICE_COLUMNS``): the tick's readings ``x`` (Sensed), command and telemetry
    ``out`` (TickOutput) and the strategy state ``s`` after it (mode, robot tanks)."""
    pos, vel, quat = x.palm_position_m, x.palm_velocity_m_s, x.palm_quat_wxyz
    f_meas, f_des = out.force_normal_meas_n, out.force_normal_des_n
    attractor, v_des = out.attractor_m, out.palm_velocity_desired_m_s
    tau_d = out.platform_torque_reflected
    angvel, f_c, t_c = x.palm_angvel_rad_s, out.force_control_n, out.torque_control_nm
    joints = x.joint_position_rad
    tanks = s.tank_j
    mode = s.mode
    row[L.T_S] = x.t_s
    row[L.GRASPED] = 1.0 if out.grasped else 0.0
    row[L.COORDINATED_FLAG] = 1.0 if (mode == COORDINATED or mode == RELEASED) else 0.0
    row[L.INPUT_VALID] = 1.0 if out.input_valid else 0.0
    row[L.HOLD_REASON] = out.hold_reason
    for i in range(2):
        row[L.FORCE_MEAS[i]] = f_meas[i]
        row[L.FORCE_DES[i]] = f_des[i]
        for r in range(3):
            row[L.PALM_X[i] + r] = pos[i, r]
            row[L.ATTRACTOR[i] + r] = attractor[i, r]
            row[L.VEL_DESIRED[i] + r] = v_des[i, r]
            row[L.PALM_VEL[i] + r] = vel[i, r]
            row[L.PALM_ANGVEL[i] + r] = angvel[i, r]
            row[L.FORCE_CONTROL[i] + r] = f_c[i, r]
            row[L.TORQUE_CONTROL[i] + r] = t_c[i, r]
        qw, qx, qy, qz = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
        row[L.PALM_NORMAL[i]] = 2 * (qx * qz + qw * qy)
        row[L.PALM_NORMAL[i] + 1] = 2 * (qy * qz - qw * qx)
        row[L.PALM_NORMAL[i] + 2] = 1 - 2 * (qx ** 2 + qy ** 2)
        for r in range(7):
            row[L.JOINTS[i] + r] = joints[i, r]
        for r in range(5):
            row[L.TAU_D[i] + r] = tau_d[i, r]
        row[L.TANK_ROBOT[i]] = tanks[i]
        row[L.POWER_ROBOT[i]] = out.port_power_w[i]
        row[L.SCALE_ROBOT[i]] = out.tank_scale[i]


@jit_inline
def write_device_columns(row: np.ndarray, ls: LoopState) -> None:
    """The columns of one log row that only the devices know (``DEVICE_COLUMNS``): the
    object and the scale, the operator's hands and feet, the platforms as they are (their
    state, the torque their motors apply, their tanks)."""
    tw, net, foot, hand = ls.twin, ls.net, ls.foot, ls.hand
    dv = tw.dev[0]
    obj = dv.object_body
    if obj >= 0:
        xpos, xquat = tw.xpos, tw.xquat
        for r in range(3):
            row[L.OBJECT_POSITION + r] = xpos[obj, r]
        for r in range(4):
            row[L.OBJECT_QUAT + r] = xquat[obj, r]
    row[L.SCALE_KG] = dv.scale_display_kg
    row[L.SCREWS_DONE] = ls.screws_done[0]
    for r in range(6):
        row[L.HAND_WRENCH + r] = hand[r]
    xi, xi_dot, tau_m = net.xi, net.xi_dot, net.got_tau
    for i in range(2):
        for r in range(5):
            row[L.XI[i] + r] = xi[i, r]
            row[L.XI_DOT[i] + r] = xi_dot[i, r]
            row[L.TAU_M[i] + r] = tau_m[i, r]
            row[L.FOOT[i] + r] = foot[i, r]
        row[L.TANK_PLATFORM[i]] = net.tank_j[i]
        row[L.POWER_PLATFORM[i]] = net.port_power_w[i]
        row[L.SCALE_PLATFORM[i]] = net.tank_scale[i]


@jit
def write_log_row(ls: LoopState) -> None:
    """One row of the trial log at the indices of :mod:`fourarm.sim.log_schema` (the
    controller's columns and the devices'), and the physics inputs where they are recorded."""
    n = ls.log_n[0]
    log = ls.log
    if n >= log.shape[0]:
        return
    row = log[n]
    write_control_columns(row, ls.x[0], ls.out[0], ls.s[0])
    write_device_columns(row, ls)
    ls.log_mode[n] = ls.s[0].mode
    ls.log_n[0] = n + 1
    record_inputs_row(ls, n)


@jit_inline
def record_inputs_row(ls: LoopState, n: int) -> None:
    """Tick ``n``'s ctrl and object wrench, where the physics inputs are recorded."""
    inputs = ls.inputs
    if n < inputs.shape[0]:
        tw = ls.twin
        obj = tw.dev[0].object_body
        ctrl = tw.ctrl
        nu = ctrl.shape[0]
        for r in range(nu):
            inputs[n, r] = ctrl[r]
        if obj >= 0:
            xfrc = tw.xfrc_applied
            for r in range(6):
                inputs[n, nu + r] = xfrc[obj, r]


@jit
def physics_half(ls: LoopState) -> None:
    """The operator's feet and hands applied (NaN -> 0), the log row, the physics."""
    tw = ls.twin
    devices.apply_feet(tw, ls.foot)
    devices.apply_object_wrench(tw, ls.hand)  # zero without hands, plus any disturbance
    write_log_row(ls)
    devices.step_physics(tw)


@jit
def next_tick(ls: LoopState, rng: np.random.Generator) -> None:
    """Finish this tick (:func:`physics_half`) and do the next one's :func:`control_half`."""
    physics_half(ls)
    draw_ft_noise(ls, rng)
    control_half(ls, rng)


@jit
def begin(ls: LoopState, rng: np.random.Generator) -> None:
    """The first tick's control half."""
    draw_ft_noise(ls, rng)
    control_half(ls, rng)


class TrialLog:
    """A view of the loop's log: one row per control tick (columns of
    :mod:`fourarm.sim.log_schema`, SI units)."""

    def __init__(self, ls: LoopState):
        self._ls = ls
        self.columns = list(L.COLUMN_NAMES)
        self.index = L.COLUMN_INDEX
        self.data = ls.log
        self.mode_codes = ls.log_mode

    @property
    def n(self) -> int:
        return int(self._ls.log_n[0])

    def column(self, name: str) -> np.ndarray:
        """The logged values of one column (a view)."""
        return self.data[: self.n, self.index[name]]

    def as_dict(self) -> dict[str, np.ndarray]:
        d = {c: self.data[: self.n, i] for i, c in enumerate(self.columns)}
        for c in L.BOOL_COLUMNS:
            d[c] = d[c].astype(bool)
        d["mode"] = np.array(MODE_NAMES, dtype=object)[self.mode_codes[: self.n]]
        d["hold_reason"] = np.array(REASONS, dtype=object)[
            d["hold_reason"].astype(np.int64)]
        return d


def _per_tick_driver(loop: ClosedLoop, max_ticks: int) -> int:
    """Any operator: its ``act`` (and ``hands``) from Python once per tick."""
    op, ls = loop.operator, loop.state
    hands = getattr(op, "hands", None) if ls.uses_hands else None
    n = 0
    while n < max_ticks and loop.tick_count < loop.n_ticks:
        ls.foot[:] = np.asarray(op.act(loop.percept(), loop.rng), dtype=float)
        if hands is not None:
            hf, ht = hands()
            ls.hand[:3], ls.hand[3:] = hf, ht
        ls.screws_done[0] = getattr(op, "screws_done", 0)
        loop.compiled(next_tick, ls, loop.twin.rng)
        loop.tick_count += 1
        n += 1
        if getattr(op, "done", False):
            break
    return n


class ClosedLoop:
    """The digital twin driven by one strategy and one operator.

    ``driver(loop, max_ticks) -> ticks`` advances the loop; the default calls the operator's
    ``act`` once per tick. A trial sets a compiled one for the virtual participant
    (``fourarm.trial.drive``). ``variant``: a registered strategy name
    (:mod:`fourarm.strategies.registry`), default ``params.strategy``. ``start``: run the
    first tick's control half now (the bridge's stand-in runs only its device halves).
    """

    def __init__(self, params: Params, operator: Operator, seed: int = 0,
                 max_time_s: float = 300.0, *, with_object: bool = True,
                 extra_bodies: str = "", initial_palms: np.ndarray | None = None,
                 driver=None, variant: str | None = None, start: bool = True):
        self.params = params
        self.operator = operator
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.twin = tw = DigitalTwin(params, seed, with_object=with_object,
                                     extra_bodies=extra_bodies)
        self.strategy = SharedControl(params, variant)
        self.dt = params.timing.control_dt_s
        palms = rest_palm_positions(params) if initial_palms is None else initial_palms
        normals = (np.array(params.arm.palm_normal_desired_left),
                   np.array(params.arm.palm_normal_desired_right))
        for i, arm in enumerate(tw.arms):
            q = solve_palm_pose(tw.model, arm, palms[i], normals[i])
            tw.set_arm_configuration(i, q)
        tw.forward()
        tw.calibrate_sensors()
        self.n_ticks = int(round(max_time_s / self.dt))
        self.tick_count = 0
        self.driver = driver or _per_tick_driver
        x = empty_sensed()
        self.state = LoopState(
            twin=tw.arrays, k=self.strategy._constants,
            s=record_array(self.strategy.initial_state()),
            x=x, out=empty_output(), joints_rad=x["joint_position_rad"][0],
            foot=np.zeros((2, 5)), hand=np.zeros(6), screws_done=np.zeros(1),
            uses_hands=hasattr(operator, "hands") and tw.has_object, control_dt_s=self.dt,
            log=np.zeros((self.n_ticks, L.N_COLUMNS)),
            log_mode=np.zeros(self.n_ticks, dtype=np.int64),
            log_n=np.zeros(1, dtype=np.int64), percept=np.zeros(N_P),
            inputs=np.zeros((0, 0)), ft_noise=np.zeros((2, 3)), net=net_state(params))
        self.log = TrialLog(self.state)
        self._specialized: dict = {}
        net = self.state.net
        if net.enabled:  # the link was up before the trial: its queues hold the last messages
            xi0 = np.array([tw.data.qpos[pf.qadr] for pf in tw.platforms])
            xid0 = np.array([tw.data.qvel[pf.dadr] for pf in tw.platforms])
            network.prefill(net, xi0, xid0, self.dt)
        if start:
            begin(self.state, tw.rng)

    # ------------------------------------------------------------------ views

    @property
    def strategy_state(self) -> StrategyState:
        return self.state.s[0]

    @property
    def mode(self) -> str:
        return MODE_NAMES[int(self.state.s[0].mode)]

    @property
    def telemetry(self) -> Telemetry:
        """The current tick's telemetry (built from the loop's state on each access)."""
        return telemetry(self.state.s[0], self.state.out[0])

    @property
    def faulted(self) -> bool:
        """A latched safe stop is in force (``fault_reason`` says why)."""
        return int(self.state.s[0].fault_reason) != 0

    @property
    def fault_reason(self) -> str:
        """Why the robots stopped ('' while they have not), with the last sample's reason for
        a run of unusable samples."""
        return fault_text(self.state.s[0])

    @property
    def last_tau_m(self) -> np.ndarray:
        return self.state.out[0].platform_torque_command

    def percept(self) -> Percept:
        """What the operator perceives now (after this tick's control half)."""
        return percept_from_buffer(self.state.percept)

    def record_inputs(self) -> np.ndarray:
        """Record every tick's ``ctrl`` (nu) and object wrench (6) from now on (the exact
        replay of :mod:`fourarm.sim.replay`; replaying them with bare ``mj_step`` is also the
        trial's physics floor in ``fourarm bench``). Returns the (n_ticks, nu + 6) array."""
        if self.state.inputs.shape[0] == self.n_ticks:  # already recording
            return self.state.inputs
        inputs = np.zeros((self.n_ticks, self.twin.model.nu + 6))
        self.state = self.state._replace(inputs=inputs)
        self.log = TrialLog(self.state)
        return inputs

    # ------------------------------------------------------------------ running

    def compiled(self, dispatcher, *args):
        """Call the compiled ``dispatcher`` with ``args`` through its machine code for their
        types, looked up once per loop (:func:`fourarm.jit.specialized`): a driver calls it
        tick after tick with the same loop state."""
        return self.prepare(dispatcher, *args)(*args)

    def prepare(self, dispatcher, *args):
        """The machine code of ``dispatcher`` for the types of ``args``, compiled (or loaded
        from the cache) now and kept for :meth:`compiled`; nothing runs."""
        fn = self._specialized.get(dispatcher)
        if fn is None:
            fn = self._specialized[dispatcher] = specialized(dispatcher, *args)
        return fn

    def advance(self, max_ticks: int) -> int:
        """Up to ``max_ticks`` ticks, stopping early at the time limit or when the operator is
        done. Returns the number of ticks run."""
        limit = min(max_ticks, self.n_ticks - self.tick_count)
        if limit <= 0:
            return 0
        return self.driver(self, limit)

    def run(self, until=None, progress=None) -> None:
        """Tick until the time limit, or until ``until(loop)`` returns True."""
        while self.tick_count < self.n_ticks:
            if not self.advance(1 if until is not None else 200):
                break
            if progress is not None:
                progress(self.tick_count, self.n_ticks)
            if until is not None and until(self):
                break
            if getattr(self.operator, "done", False):
                break
