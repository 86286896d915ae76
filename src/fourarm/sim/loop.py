"""The fixed-rate loop: ports -> strategy -> ports, the operator's feet, and the trial log.

One :class:`ClosedLoop` owns the twin, the strategy state and the log. Each control tick
(200 Hz): read both arms and both platforms through their ports, build the Observation, step
the strategy, write the wrench and platform torques back through the ports, let the operator
apply its foot forces, log one row, then advance ``substeps`` physics steps with the controls
held (zero-order hold, as on the real 200 Hz node).
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from fourarm.params.geometry import rest_palm_positions
from fourarm.params.model import Params
from fourarm.sim.ik import solve_palm_pose
from fourarm.sim.twin import DigitalTwin
from fourarm.strategies import Observation, SharedControl
from fourarm.strategies.kernel import MODE_CODES, MODE_NAMES
from fourarm.strategies.types import Telemetry

SIDE_NAMES = ("left", "right")


class Percept(NamedTuple):
    """What an operator can perceive at one instant (positions world frame). Immutable; a
    named tuple because one is built per planning update in the compiled loop."""

    t_s: float
    palm_position_m: np.ndarray  # (2, 3) seen
    object_position_m: np.ndarray  # (3,) seen
    object_quat_wxyz: np.ndarray  # (4,) seen
    scale_kg: float  # read on the display
    xi: np.ndarray  # (2, 5) felt (proprioception)
    xi_dot: np.ndarray  # (2, 5) felt
    tau_rendered: np.ndarray  # (2, 5) felt: the platform motors' torque on the foot
    mode: str  # shown on the set-up's status display


class Operator(Protocol):
    name: str

    def act(self, percept: Percept, rng: np.random.Generator) -> np.ndarray:
        """Foot forces and torques (2, 5) on the platform joints, xi order (N, N·m)."""


def _columns() -> list[str]:
    cols = ["t_s", "grasped", "coordinated", "input_valid", "object_x", "object_y", "object_z",
            "object_qw", "object_qx", "object_qy", "object_qz", "scale_kg", "screws_done",
            "hand_force_x", "hand_force_y", "hand_force_z", "hand_torque_x", "hand_torque_y",
            "hand_torque_z"]
    for s in SIDE_NAMES:
        cols += [f"force_meas_{s}_n", f"force_des_{s}_n"]
        for name in ("x", "xd", "vd", "zo", "v"):
            cols += [f"{name}_{s}_{a}" for a in "xyz"]
        cols += [f"q_{s}_{k}" for k in range(1, 8)]
        cols += [f"xi_{s}_{k}" for k in range(1, 6)]
        cols += [f"tau_d_{s}_{k}" for k in range(1, 6)]
        cols += [f"tau_m_{s}_{k}" for k in range(1, 6)]
        cols += [f"foot_{s}_{k}" for k in range(1, 6)]
    return cols


class TrialLog:
    """Preallocated column store, one row per control tick (flat scalar columns, SI units)."""

    def __init__(self, n_rows: int):
        self.columns = _columns()
        self.index = {c: i for i, c in enumerate(self.columns)}
        self.data = np.zeros((n_rows, len(self.columns)))
        self.mode_codes = np.zeros(n_rows, dtype=np.int64)  # kernel.MODE_NAMES index
        self.n = 0

    def slice(self, name: str) -> int:
        return self.index[name]

    def as_dict(self) -> dict[str, np.ndarray]:
        d = {c: self.data[: self.n, i] for i, c in enumerate(self.columns)}
        for c in ("grasped", "coordinated", "input_valid"):
            d[c] = d[c].astype(bool)
        d["mode"] = np.array(MODE_NAMES, dtype=object)[self.mode_codes[: self.n]]
        return d


class ClosedLoop:
    """The digital twin driven by one strategy and one operator."""

    def __init__(self, params: Params, operator: Operator, seed: int = 0,
                 max_time_s: float = 300.0, *, with_object: bool = True,
                 extra_bodies: str = "", initial_palms: np.ndarray | None = None):
        self.params = params
        self.operator = operator
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.twin = DigitalTwin(params, seed, with_object=with_object, extra_bodies=extra_bodies)
        self.strategy = SharedControl(params)
        self.dt = params.timing.control_dt_s
        palms = rest_palm_positions(params) if initial_palms is None else initial_palms
        normals = (np.array(params.arm.palm_normal_desired_left),
                   np.array(params.arm.palm_normal_desired_right))
        for i, arm in enumerate(self.twin.arms):
            q = solve_palm_pose(self.twin.model, arm, palms[i], normals[i])
            self.twin.set_arm_configuration(i, q)
        self.twin.forward()
        self.twin.calibrate_sensors()
        self.state = self.strategy.initial_state()
        self.n_ticks = int(round(max_time_s / self.dt))
        self.log = TrialLog(self.n_ticks)
        self.last_tau_m = np.zeros((2, 5))
        self.mode = "individual"
        self.telemetry: Telemetry | None = None
        self.tick_count = 0
        self.hand = (np.zeros(3), np.zeros(3))
        self._fast = None
        # the virtual participant's planning layer compiled in advance() (False: its Python
        # ``plan``, the readable reference; both give the same trial, tested)
        self.compiled_planner = True

    # ------------------------------------------------------------------

    def percept(self) -> Percept:
        tw = self.twin
        d = tw.data
        palms = np.array([d.site_xpos[a.palm_site] for a in tw.arms])
        if tw.has_object:
            opos, oquat = tw.object_pose()
        else:
            opos, oquat = np.full(3, np.nan), np.array((1.0, 0, 0, 0))
        xi = np.array([d.qpos[pf.qadr] for pf in tw.platforms])
        xid = np.array([d.qvel[pf.dadr] for pf in tw.platforms])
        return Percept(tw.time_s, palms, opos, oquat, tw.scale_reading_kg(), xi, xid,
                       self.last_tau_m.copy(), self.mode)

    def tick(self) -> Telemetry:
        """One control tick in readable Python: the specification of :meth:`advance`."""
        if self._fast is not None:
            raise RuntimeError("ClosedLoop.tick() after advance(): the compiled path owns "
                               "the state of this loop")
        tw = self.twin
        arms = [a.read() for a in tw.arms]
        plats = [pf.read() for pf in tw.platforms]
        obs = Observation(
            t_s=tw.time_s,
            palm_position_m=np.array([a.palm_position_m for a in arms]),
            palm_velocity_m_s=np.array([a.palm_velocity_m_s for a in arms]),
            palm_quat_wxyz=np.array([a.palm_quat_wxyz for a in arms]),
            palm_angvel_rad_s=np.array([a.palm_angvel_rad_s for a in arms]),
            palm_force_n=np.array([a.palm_force_n for a in arms]),
            xi=np.array([pl.xi for pl in plats]),
            xi_dot=np.array([pl.xi_dot for pl in plats]),
        )
        self.state, cmd, tel = self.strategy.step(self.state, obs, self.dt)
        for i, arm in enumerate(tw.arms):
            arm.command_wrench(cmd.force_control_n[i], cmd.torque_control_nm[i])
        for i, pf in enumerate(tw.platforms):
            pf.command_torque(cmd.platform_torque_command[i])
        self.last_tau_m = cmd.platform_torque_command
        self.mode = tel.mode
        foot = self.operator.act(self.percept(), self.rng)
        foot = np.where(np.isfinite(foot), foot, 0.0)
        for i, pf in enumerate(tw.platforms):
            pf.apply_foot(foot[i])
        hands = getattr(self.operator, "hands", None)
        if hands is not None and tw.has_object:
            hf, ht = hands()
            tw.apply_object_wrench(np.nan_to_num(hf), np.nan_to_num(ht))
            self.hand = (hf, ht)
        self._log(obs, arms, cmd, tel, foot)
        tw.step_physics()
        tw.update_scale(self.dt)
        self.telemetry = tel
        self.tick_count += 1
        return tel

    def _log(self, obs, arms, cmd, tel, foot) -> None:
        log = self.log
        if log.n >= log.data.shape[0]:
            return
        row = log.data[log.n]
        ix = log.index
        row[ix["t_s"]] = obs.t_s
        row[ix["grasped"]] = tel.grasped
        row[ix["coordinated"]] = tel.coordinated
        row[ix["input_valid"]] = tel.input_valid
        if self.twin.has_object:
            pos, quat = self.twin.object_pose()
            row[ix["object_x"]:ix["object_x"] + 3] = pos
            row[ix["object_qw"]:ix["object_qw"] + 4] = quat
        row[ix["scale_kg"]] = self.twin.scale_reading_kg()
        row[ix["screws_done"]] = getattr(self.operator, "screws_done", 0)
        row[ix["hand_force_x"]:ix["hand_force_x"] + 3] = self.hand[0]
        row[ix["hand_torque_x"]:ix["hand_torque_x"] + 3] = self.hand[1]
        for i, s in enumerate(SIDE_NAMES):
            row[ix[f"force_meas_{s}_n"]] = tel.force_normal_meas_n[i]
            row[ix[f"force_des_{s}_n"]] = tel.force_normal_des_n[i]
            row[ix[f"x_{s}_x"]:ix[f"x_{s}_x"] + 3] = obs.palm_position_m[i]
            row[ix[f"xd_{s}_x"]:ix[f"xd_{s}_x"] + 3] = tel.attractor_m[i]
            row[ix[f"vd_{s}_x"]:ix[f"vd_{s}_x"] + 3] = cmd.palm_velocity_desired_m_s[i]
            q = obs.palm_quat_wxyz[i]
            row[ix[f"zo_{s}_x"]:ix[f"zo_{s}_x"] + 3] = (
                2 * (q[1] * q[3] + q[0] * q[2]), 2 * (q[2] * q[3] - q[0] * q[1]),
                1 - 2 * (q[1] ** 2 + q[2] ** 2))
            row[ix[f"v_{s}_x"]:ix[f"v_{s}_x"] + 3] = obs.palm_velocity_m_s[i]
            row[ix[f"q_{s}_1"]:ix[f"q_{s}_1"] + 7] = arms[i].joint_position_rad
            row[ix[f"xi_{s}_1"]:ix[f"xi_{s}_1"] + 5] = obs.xi[i]
            row[ix[f"tau_d_{s}_1"]:ix[f"tau_d_{s}_1"] + 5] = cmd.platform_torque_reflected[i]
            row[ix[f"tau_m_{s}_1"]:ix[f"tau_m_{s}_1"] + 5] = cmd.platform_torque_command[i]
            row[ix[f"foot_{s}_1"]:ix[f"foot_{s}_1"] + 5] = foot[i]
        log.mode_codes[log.n] = MODE_CODES[tel.mode]
        log.n += 1

    def fast_driver(self):
        """The compiled path's driver (created, with the first tick's first half, once)."""
        from fourarm.sim import fastloop

        if self._fast is None:
            self._fast = fastloop.FastDriver(self)
            self._fast.first_half()
        return self._fast

    def advance(self, max_ticks: int) -> int:
        """Up to ``max_ticks`` ticks through the compiled loop (``fourarm.sim.fastloop``),
        the same ticks as :meth:`tick` (tested), stopping early at the time limit or when the
        operator is done. Returns the number of ticks run. Falls back to :meth:`tick` where
        MuJoCo's C library cannot be linked."""
        from fourarm.sim import fastloop

        if not fastloop.AVAILABLE:
            n = 0
            while n < max_ticks and self.tick_count < self.n_ticks:
                self.tick()
                n += 1
                if getattr(self.operator, "done", False):
                    break
            return n
        done = self.fast_driver().advance(max_ticks, self.n_ticks - self.tick_count)
        self.tick_count += done
        return done

    def run(self, until=None, progress=None) -> None:
        """Tick until the time limit, or until ``until(loop)`` returns True."""
        for k in range(self.n_ticks - self.tick_count):
            self.tick()
            if progress is not None and k % 200 == 0:
                progress(self.tick_count, self.n_ticks)
            if until is not None and until(self):
                break
            if getattr(self.operator, "done", False):
                break
