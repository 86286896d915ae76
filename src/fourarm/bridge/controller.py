"""``fourarm control``: the strategy loop talking only to the network (issue 15).

Each tick: the devices' state (arms: joints, palm pose and twist, F/T wrench; platforms:
position, speed, effort; :mod:`fourarm.bridge.link`) fills one Sensed record, the strategy's
compiled tick (:func:`fourarm.strategies.tick.tick_records`, the one every trial runs) gives
the command, which goes back as the arms' wrench (with the desired twist, for logging) and
the platforms' torques. The controller writes the trial log: its own columns from the tick
(:func:`fourarm.sim.loop.write_control_columns`), the devices' columns from their
``log_row`` messages where devices send them (the stand-in does; on hardware a motion-capture
and scale node would, else those columns stay NaN). It ends a trial as ``fourarm run`` does:
at the time limit, one tick after the participant is done, or within 2 s of a safe stop.

- **lockstep**: one tick per device tick, every message used once (the bit-for-bit mode).
- **realtime**: a tick on each new device state, with the newest sample of every topic.

The clock (``clock``): with ``devices`` (the stand-in's way) each tick's exact trial time and
sample times come in the devices' ``step`` message. With ``stamps`` (drivers that publish only
the standard messages) the controller ticks on its own clock at the control rate with the
newest sample of each topic, the sample times are the messages' header stamps (ROS time: the
wall clock, on this machine or synchronised to it), and the trial time is the wall clock
since the first tick (no energy packets come back, so the platforms' tanks cannot run
there).

The watchdog (:mod:`fourarm.bridge.watchdog`) logs every silence of the devices and its end;
after ``give_up_s`` of silence the controller ends with a clear message and exit status 4,
and writes the trial up to there.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from fourarm.bridge import codec, link
from fourarm.bridge import messages as m
from fourarm.bridge.watchdog import DEFAULT_GIVE_UP_S, DEFAULT_PERIODS, Watchdog
from fourarm.deadlines import DeadlineMonitor
from fourarm.errors import ConfigError
from fourarm.jit import jit, specialized
from fourarm.params import Params
from fourarm.sim import log_schema as L
from fourarm.sim.loop import TrialLog, write_control_columns
from fourarm.strategies import SharedControl
from fourarm.strategies.safety import fault_text
from fourarm.strategies.state import empty_output, empty_sensed, record_array
from fourarm.strategies.tick import tick
from fourarm.trial.run import CHUNK_S

EXIT_DEVICES_LOST = 4
CLOCKS = ("devices", "stamps")
START_TIMEOUT_S = 600.0  # the other process may be compiling (a cold cache: minutes)


class ControlState(NamedTuple):
    """The controller's whole state: the strategy's records and the trial log (the names
    and layout of :class:`fourarm.sim.loop.LoopState`, without the twin)."""

    k: np.ndarray  # (1,) StrategyConstants record
    s: np.ndarray  # (1,) StrategyState record
    x: np.ndarray  # (1,) Sensed record: the tick's readings, from the messages
    out: np.ndarray  # (1,) TickOutput record
    control_dt_s: float
    log: np.ndarray  # (n_ticks, N_COLUMNS)
    log_mode: np.ndarray  # (n_ticks,) int64
    log_n: np.ndarray  # (1,) int64


@jit
def control_tick(st: ControlState, n: int) -> None:
    """The strategy's tick on the readings in ``st.x``, and the controller's columns of log
    row ``n``."""
    tick(st.k[0], st.s[0], st.x[0], st.control_dt_s, st.out[0])
    write_control_columns(st.log[n], st.x[0], st.out[0], st.s[0])
    st.log_mode[n] = st.s[0].mode
    st.log_n[0] = n + 1


class Controller:
    """One strategy over the bridge. The attributes a finished trial needs
    (:func:`fourarm.trial.run.trial_result`) are those of a :class:`ClosedLoop`: ``log``,
    ``strategy``, ``state``, ``tick_count``, ``faulted``, ``fault_reason``."""

    def __init__(self, p: Params, variant: str | None = None, mode: str = "lockstep",
                 max_time_s: float = 300.0, domain_id: int = 0, interface: str = "lo",
                 watchdog_periods: int = DEFAULT_PERIODS,
                 give_up_s: float = DEFAULT_GIVE_UP_S, clock: str = "devices"):
        if clock not in CLOCKS:
            raise ConfigError(f"--clock {clock!r}: expected one of {', '.join(CLOCKS)}")
        if clock == "stamps" and mode == "lockstep":
            raise ConfigError("--clock stamps needs --bridge realtime (lockstep steps on the "
                              "devices' step messages)")
        self.p, self.mode, self.clock = p, mode, clock
        self.dt = p.timing.control_dt_s
        self.strategy = SharedControl(p, variant)
        self.n_ticks = int(round(max_time_s / self.dt))
        self.state = ControlState(
            k=self.strategy._constants, s=record_array(self.strategy.initial_state()),
            x=empty_sensed(), out=empty_output(), control_dt_s=self.dt,
            log=np.full((self.n_ticks, L.N_COLUMNS), np.nan),
            log_mode=np.zeros(self.n_ticks, dtype=np.int64), log_n=np.zeros(1, dtype=np.int64))
        self.log = TrialLog(self.state)
        self.watchdog = Watchdog(self.dt, "device state", watchdog_periods, give_up_s)
        self._warm()
        self.link = link.Link.open(
            mode, publish=[*link.command_topics(), link.CONTROLLER_STEP],
            take=[*link.state_topics(), link.DEVICE_STEP, link.DEVICE_LOG],
            domain_id=domain_id, interface=interface)
        self.state_names = [n for n, _ in link.state_topics()]
        if clock == "devices":
            self.state_names.append(link.DEVICE_STEP[0])
        self.device_columns = np.array(L.DEVICE_COLUMNS)
        self.tick_count = 0
        self.message = ""
        self._row_of_device_tick: dict[int, int] = {}  # device tick -> log row
        self._last_device_tick = -1
        self._last: dict = {}  # the newest usable sample of each state topic
        self._t0_wall: float | None = None  # clock = stamps: the wall clock at trial time 0
        self.deadlines = DeadlineMonitor(self.dt, follow=clock == "devices")

    def _warm(self) -> None:
        st = self.state  # compiled (or loaded) before the devices wait on us
        self._tick = specialized(control_tick, st, 0)

    # ---------------------------------------------------------------- views

    @property
    def faulted(self) -> bool:
        return int(self.state.s[0].fault_reason) != 0

    @property
    def fault_reason(self) -> str:
        return fault_text(self.state.s[0])

    # ---------------------------------------------------------------- one tick

    def _control(self, got: dict) -> int:
        """The tick on one set of device messages: readings, strategy, commands out, the
        controller's columns of the row. Returns the device tick answered."""
        st = self.state
        codec.read_state(got, st.x[0])
        n = self.tick_count
        self._tick(st, n)
        device_tick = int(got[link.DEVICE_STEP[0]].tick)
        self._last_device_tick = device_tick
        for name, msg in codec.command_messages(st.out[0], int(st.s[0].mode), device_tick,
                                                float(st.x[0].t_s)).items():
            self.link.publish(name, msg)
        self._row_of_device_tick[device_tick] = n
        self._row_of_device_tick.pop(device_tick - 400, None)
        self.tick_count = n + 1
        return device_tick

    def _log_rows(self, wait_for: int | None) -> bool:
        """The devices' columns from their log rows (waiting for device tick ``wait_for``
        in lockstep); returns whether the devices said they are done."""
        done = False
        if self.clock == "stamps":  # no device ticks to align their rows with
            return done
        name = link.DEVICE_LOG[0]
        deadline = time.monotonic() + self.watchdog.give_up_s
        while True:
            row = self.link.take_one(name, check=codec.check)
            if row is None:
                if wait_for is None or time.monotonic() > deadline:
                    return done
                self.link.wait([name], 0.002)
                continue
            n = self._row_of_device_tick.get(int(row.tick))
            if n is not None:
                self.state.log[n, self.device_columns] = row.values
            done = done or bool(row.done)
            if wait_for is not None and int(row.tick) >= wait_for:
                return done

    def _wait_own_clock(self) -> dict | None:
        """``clock = stamps``: the newest sample of each topic at the next period of the
        controller's own clock, with a ``step`` made from their header stamps; None when the
        devices went silent for ``give_up_s``."""
        dm = self.deadlines
        while True:
            deadline = dm.next_deadline_s()
            now = time.monotonic()
            if deadline is not None and deadline > now:
                time.sleep(deadline - now)
            more = self.link.gather(self.state_names, 0.0, newest=True, check=codec.check)
            if self._t0_wall is None:
                self._t0_wall = time.time()
            t = time.time() - self._t0_wall
            if more:
                self._last.update(more)
                self.watchdog.fed(t)
            if len(self._last) == len(self.state_names) and not self.watchdog.check(t):
                stamps = [m.seconds(self._last[link.side_topic(s, suf)].header.stamp)
                          - self._t0_wall for suf in ("arm/joint_states", "platform/joint_states")
                          for s in link.SIDES]
                got = dict(self._last)
                got[link.DEVICE_STEP[0]] = m.Step(
                    m.Header(m.stamp(t), "world"), self.tick_count, t,
                    [stamps[0], stamps[1], stamps[2], stamps[3]], [], 0, False)
                return got
            dm.tick(time.monotonic())  # a period with nothing to do still passes
            if self.watchdog.gone():
                self.message = (f"no state from the devices for {self.watchdog.give_up_s:.1f} "
                                f"s (the drivers stopped): trial ended at t = {t:.2f} s, "
                                "written up to there")
                return None

    def _wait_state(self) -> dict | None:
        """One set of device messages (lockstep: the next; realtime: the newest, once a new
        device tick came), or None when the devices went silent for ``give_up_s``."""
        t = float(self.state.x[0].t_s)
        newest = self.mode == "realtime"
        got: dict = {}
        step_name = link.DEVICE_STEP[0]
        while True:
            names = self.state_names if newest else [n for n in self.state_names
                                                     if n not in got]
            more = self.link.gather(names, self.watchdog.timeout_s, newest=newest,
                                    check=codec.check)
            if newest:
                step = more.get(step_name)
                if step is not None and int(step.tick) > self._last_device_tick:
                    got = more
                    for n in self.state_names:  # a topic not newer this time: its last
                        got.setdefault(n, self._last.get(n))
                    if all(v is not None for v in got.values()):
                        self._last_device_tick = int(step.tick)
                        self._last = dict(got)
                        self.watchdog.fed(t)
                        return got
            else:
                got.update(more)
                if len(got) == len(self.state_names):
                    self.watchdog.fed(t)
                    return got
                if more:
                    self.watchdog.fed(t)
                    continue
            self.watchdog.check(t)
            if self.watchdog.gone():
                self.message = (f"no state from the devices for {self.watchdog.give_up_s:.1f} "
                                f"s (the stand-in or the drivers stopped): trial ended at "
                                f"t = {t:.2f} s, written up to there")
                return None

    # ---------------------------------------------------------------- the run

    def run(self, progress=None) -> int:
        """The trial: 0, or EXIT_DEVICES_LOST with :attr:`message`. ``progress(done,
        total)`` is called every second of trial time."""
        self.link.wait_matched(START_TIMEOUT_S, "devices")
        self.watchdog.fed(0.0)  # the silence counts from now, not from the start-up
        chunk = max(1, int(round(CHUNK_S / self.dt)))
        every = max(1, int(round(1.0 / self.dt)))
        lockstep = self.mode == "lockstep"
        dm = self.deadlines  # on the devices' clock it follows their pace, else keeps its own
        rc = 0
        while self.tick_count < self.n_ticks:
            got = self._wait_own_clock() if self.clock == "stamps" else self._wait_state()
            if got is None:
                rc = EXIT_DEVICES_LOST
                break
            dm.tick(time.monotonic())
            device_tick = self._control(got)
            done = self._log_rows(device_tick if lockstep else None)
            if progress is not None and self.tick_count % every == 0:
                progress(self.tick_count, self.n_ticks)
            if done or (self.tick_count % chunk == 0 and self.faulted):
                break
        t = float(self.state.x[0].t_s)
        end = codec.command_messages(self.state.out[0], int(self.state.s[0].mode),
                                     max(self._last_device_tick, 0), t, done=True)
        self.link.publish(link.CONTROLLER_STEP[0], end[link.CONTROLLER_STEP[0]])
        if not lockstep:
            time.sleep(0.05)
            self._log_rows(None)
        return rc

    def report(self) -> dict:
        """The bridge's side of the trial: mode, the controller's tick period (p50, p99,
        max, missed deadlines), the watchdog's events, the messages dropped as malformed."""
        return {"mode": self.mode, "clock": self.clock, "rate_hz": round(1.0 / self.dt, 3),
                "period": self.deadlines.summary(), "events": self.watchdog.events,
                "dropped": dict(self.link.dropped)}
