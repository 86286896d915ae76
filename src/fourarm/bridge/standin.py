"""``fourarm serve``: a stand-in for the hardware (issue 15). The digital twin, with an
operator on the platforms, behind the messages the real drivers publish and accept
(:mod:`fourarm.bridge.link`).

Each tick the stand-in runs the devices' halves of the closed loop, the same compiled
functions as an in-process trial (:func:`fourarm.sim.loop.sense_half`,
:func:`~fourarm.sim.loop.act_half`, the operator, :func:`~fourarm.sim.loop.physics_half`),
with the strategy's tick replaced by the exchange with the controller: publish the state,
wait for the commands, apply them. In **lockstep** it steps only when the commands arrive, so
a trial over the bridge is the in-process trial bit for bit. In **realtime** it steps at the
wall clock's pace; a command that is late is replaced by the last one (zero-order hold, as
the arm drivers do), and after the watchdog's silence (:mod:`fourarm.bridge.watchdog`) the
arms hold with damping and the platforms are freed, until commands come back.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from fourarm.bridge import codec, link
from fourarm.bridge import messages as m
from fourarm.bridge.watchdog import DEFAULT_GIVE_UP_S, DEFAULT_PERIODS, Watchdog
from fourarm.deadlines import DeadlineMonitor
from fourarm.jit import jit, specialized
from fourarm.operator.participant import VirtualParticipant
from fourarm.params import Params
from fourarm.sim import log_schema as L
from fourarm.sim.loop import (
    ClosedLoop,
    LoopState,
    act_half,
    draw_ft_noise,
    physics_half,
    sense_half,
    write_device_columns,
)
from fourarm.sim.replay import Recording
from fourarm.strategies.tick import hold_records
from fourarm.trial.drive import participant_act

START_TIMEOUT_S = 600.0  # the other process may be compiling (a cold cache: minutes)


@jit
def devices_sense(ls: LoopState, rng: np.random.Generator) -> None:
    """The first tick's readings (the state the controller gets first)."""
    draw_ft_noise(ls, rng)
    sense_half(ls, rng)


@jit
def devices_advance(ls: LoopState, row: np.ndarray, rng: np.random.Generator) -> None:
    """The devices' columns of this tick's log row into ``row``, the physics, the next
    tick's readings."""
    write_device_columns(row, ls)
    physics_half(ls)
    draw_ft_noise(ls, rng)
    sense_half(ls, rng)


class StandIn:
    """The twin and an operator behind the bridge's messages. ``participant``: 'default',
    'scripted' or a participant TOML file (as ``fourarm run``)."""

    def __init__(self, p: Params, participant="default", seed: int = 0,
                 max_time_s: float = 300.0, mode: str = "lockstep", domain_id: int = 0,
                 interface: str = "lo", variant: str | None = None,
                 watchdog_periods: int = DEFAULT_PERIODS,
                 give_up_s: float = DEFAULT_GIVE_UP_S):
        from fourarm.trial.run import make_operator

        self.p, self.mode = p, mode
        self.dt = p.timing.control_dt_s
        self.watchdog = Watchdog(self.dt, "commands", watchdog_periods, give_up_s)
        self.op = make_operator(participant, p, seed)
        self.loop = ClosedLoop(p, self.op, seed=seed, max_time_s=max_time_s, start=False,
                               variant=variant)
        # the exact replay (replay.npz) is the devices' record: they have the physics
        self.recording = Recording(self.loop) if p.sim.record_replay else None
        self.row = np.full(L.N_COLUMNS, np.nan)
        self.device_columns = np.array(L.DEVICE_COLUMNS)
        self._warm()  # compile (or load) before the controller is waiting on us
        self.link = link.Link.open(
            mode, publish=[*link.state_topics(), link.DEVICE_STEP, link.DEVICE_LOG],
            take=[*link.command_topics(), link.CONTROLLER_STEP], domain_id=domain_id,
            interface=interface)
        self.commands = [n for n, _ in link.command_topics()] + [link.CONTROLLER_STEP[0]]
        self.ticks = 0
        self.round_trips_s: list[float] = []
        self.late = 0
        self.held = 0  # ticks the watchdog held the arms and freed the platforms
        self.message = ""

    def _warm(self) -> None:
        loop, ls = self.loop, self.loop.state
        rng = loop.twin.rng
        calls = [(devices_sense, ls, rng), (devices_advance, ls, self.row, rng),
                 (act_half, ls, rng)]
        if isinstance(self.op, VirtualParticipant):
            calls.append((participant_act, ls, self.op.model, self.op.rng, self.op.leg_rng))
        for fn, *args in calls:
            loop.prepare(fn, *args)
        self._hold_records = specialized(hold_records, ls.k, ls.x, ls.out, True)

    # ---------------------------------------------------------------- one tick

    def _operator(self) -> bool:
        """The operator's feet and hands, from the percept; returns done."""
        loop, ls = self.loop, self.loop.state
        if isinstance(self.op, VirtualParticipant):
            return bool(loop.compiled(participant_act, ls, self.op.model, self.op.rng,
                                      self.op.leg_rng))
        ls.foot[:] = np.asarray(self.op.act(loop.percept(), loop.rng), dtype=float)
        if ls.uses_hands and hasattr(self.op, "hands"):
            hf, ht = self.op.hands()
            ls.hand[:3], ls.hand[3:] = hf, ht
        ls.screws_done[0] = getattr(self.op, "screws_done", 0)
        return bool(getattr(self.op, "done", False))

    def _publish_state(self, done: bool = False) -> None:
        """This tick's state; realtime stamps are ROS time (the wall clock), lockstep ones
        the trial time."""
        ls = self.loop.state
        offset = time.time() - float(ls.x[0].t_s) if self.mode == "realtime" else 0.0
        for name, msg in codec.state_messages(ls.x[0], ls.net.got_tau, self.ticks, done,
                                              offset).items():
            self.link.publish(name, msg)

    def _stop(self, got: dict) -> bool:
        step = got.get(link.CONTROLLER_STEP[0])
        return step is not None and step.done

    def _answered(self, got: dict) -> bool:
        """Every command is there, and the controller's step answers this tick (a command
        left over from an earlier tick does not end the wait)."""
        step = got.get(link.CONTROLLER_STEP[0])
        return len(got) == len(self.commands) and int(step.tick) >= self.ticks

    def _controller_gone(self) -> int:
        self.message = (f"no commands from the controller for {self.watchdog.give_up_s:.1f} s: "
                        "it is gone")
        return 4

    def _hold(self) -> None:
        """The watchdog's hold: damping on the arms, no torque on the platforms."""
        ls = self.loop.state
        self._hold_records(ls.k, ls.x, ls.out, True)

    def _step(self, done_before: bool) -> bool:
        """Apply the command in ``ls.out`` and advance one tick; returns the operator's
        done (sticky)."""
        loop, ls = self.loop, self.loop.state
        loop.compiled(act_half, ls, loop.twin.rng)
        loop.tick_count = self.ticks
        if self.recording is not None:  # where an in-process trial stores it: between the
            self.recording.keyframe()  # tick's commands and the operator's move
        done = self._operator() or done_before
        t_s = float(ls.x[0].t_s)
        loop.compiled(devices_advance, ls, self.row, loop.twin.rng)
        self.link.publish(link.DEVICE_LOG[0], m.LogRow(
            m.Header(m.stamp(t_s), "world"), self.ticks,
            self.row[self.device_columns].tolist(), done))
        self.ticks += 1
        return done

    # ---------------------------------------------------------------- the run

    def run(self) -> int:
        """Serve until the controller ends the trial (0) or goes silent for ``give_up_s``
        (4, with :attr:`message`)."""
        self.link.wait_matched(START_TIMEOUT_S, "controller")
        print("fourarm serve: the controller is here; serving", file=sys.stderr, flush=True)
        loop = self.loop
        loop.compiled(devices_sense, loop.state, loop.twin.rng)
        self.watchdog.fed(0.0)
        if self.mode == "lockstep":
            return self._run_lockstep()
        return self._run_realtime()

    def _run_lockstep(self) -> int:
        ls, done = self.loop.state, False
        while True:
            self._publish_state()
            t_pub = time.monotonic()
            got: dict = {}
            while len(got) < len(self.commands) and not self._stop(got):
                more = self.link.gather([n for n in self.commands if n not in got],
                                        self.watchdog.timeout_s, check=codec.check,
                                        stop=self._stop)
                got.update(more)
                if more:
                    self.watchdog.fed(float(ls.x[0].t_s))
                elif self.watchdog.check(float(ls.x[0].t_s)) and self.watchdog.gone():
                    return self._controller_gone()
            if self._stop(got):
                return 0
            self.round_trips_s.append(time.monotonic() - t_pub)
            ls.s[0].mode = codec.read_commands(got, ls.out[0])
            done = self._step(done)

    def _run_realtime(self) -> int:
        ls, done = self.loop.state, False
        self.deadlines = dm = DeadlineMonitor(self.dt)
        sent_at: dict[int, float] = {}
        while True:
            deadline = dm.next_deadline_s()
            now = time.monotonic()
            if deadline is not None and deadline > now:
                time.sleep(deadline - now)
            dm.tick(time.monotonic())
            self._publish_state()
            sent_at[self.ticks] = time.monotonic()
            sent_at.pop(self.ticks - 50, None)
            answer_by = dm.next_deadline_s() - 0.2 * self.dt
            got = self.link.gather(self.commands, max(answer_by - time.monotonic(), 0.0),
                                   newest=True, check=codec.check, stop=self._stop,
                                   complete=self._answered)
            if self._stop(got):
                return 0
            step = got.get(link.CONTROLLER_STEP[0])
            fresh = len(got) == len(self.commands)
            t = float(ls.x[0].t_s)
            if fresh:
                self.watchdog.fed(t)
                if step.tick in sent_at:
                    self.round_trips_s.append(time.monotonic() - sent_at[step.tick])
                ls.s[0].mode = codec.read_commands(got, ls.out[0])
                if step.tick != self.ticks:
                    self.late += 1
            else:
                self.late += 1
                if self.watchdog.check(t):
                    if self.watchdog.gone():
                        return self._controller_gone()
                    self._hold()  # else: the last command again (zero-order hold)
                    self.held += 1
            done = self._step(done)

    def report(self) -> dict:
        """What only the devices know of the trial: the participant's workload proxies,
        the devices' timing, the watchdog's events, the messages dropped."""
        rt = np.asarray(self.round_trips_s) * 1e3
        out = {"participant": getattr(self.op, "name", "operator"), "ticks": self.ticks,
               "late_commands": self.late, "held_ticks": self.held, "events": self.watchdog.events,
               "dropped": dict(self.link.dropped),
               "round_trip_ms": {"p50": float(np.percentile(rt, 50)),
                                 "p99": float(np.percentile(rt, 99)),
                                 "max": float(rt.max())} if rt.size else None}
        if hasattr(self.op, "workload_proxies"):
            out["workload_proxies"] = self.op.workload_proxies()
        if hasattr(self, "deadlines"):
            out["period"] = self.deadlines.summary()
        return out


def serve(p: Params, report: Path | None = None, replay: Path | None = None, **kw) -> int:
    """Run a stand-in (keywords of :class:`StandIn`); write its :meth:`StandIn.report` as
    JSON to ``report`` and the trial's exact replay (``replay.npz``, :mod:`fourarm.sim.replay`)
    to ``replay``. Returns the exit status (0, or 4 when the controller went silent)."""
    s = StandIn(p, **kw)
    try:
        rc = s.run()
    finally:
        s.loop.tick_count = s.ticks
        if replay is not None and s.recording is not None:
            s.recording.save(Path(replay))
        if report is not None:
            tmp = Path(report).with_name(Path(report).name + ".tmp")
            tmp.write_text(json.dumps(s.report(), indent=2) + "\n")
            tmp.replace(report)
        s.link.close()
    if s.message:
        print(f"fourarm serve: {s.message}", file=sys.stderr)
    return rc
