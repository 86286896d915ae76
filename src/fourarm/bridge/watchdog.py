"""When the other end of the bridge goes quiet (issue 15).

Each end keeps one :class:`Watchdog` on what it receives: the controller on the devices'
state, the devices on the controller's commands. No message for ``periods`` control periods
trips it: the devices then hold the arms with damping and free the platforms (as the
strategy's own safe command, :func:`fourarm.strategies.arm.hold`); the controller stops
commanding. The first message after that recovers it. No message for ``give_up_s`` ends the
run with a clear message (the other end is gone). Every trip and recovery is an event with
its wall-clock and trial time.

Default ``periods`` = 10 (50 ms at 200 Hz): long enough that the jitter of a loaded desktop
(loopback round trips of ~1 ms, scheduler stalls of 10-20 ms) never trips it, short enough
that an arm at the 0.6 m/s safety limit moves at most 3 cm without supervision; KUKA FRI
drops out of command mode after a few missed 1 ms cycles for the same reason, over a faster
link. Default ``give_up_s`` = 3 s: a paused process (a debugger, SIGSTOP) may come back;
3 s without a sample is a device gone.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

DEFAULT_PERIODS = 10
DEFAULT_GIVE_UP_S = 3.0


@dataclass
class Watchdog:
    """``period_s`` the control period; ``periods`` the silent periods that trip it;
    ``give_up_s`` the silence that ends the run; ``what`` names the awaited messages."""

    period_s: float
    what: str
    periods: int = DEFAULT_PERIODS
    give_up_s: float = DEFAULT_GIVE_UP_S
    tripped: bool = False
    events: list = field(default_factory=list)
    _last_s: float = field(default_factory=time.monotonic)
    _t0: float = field(default_factory=time.monotonic)

    def __post_init__(self):
        if self.periods < 1:
            raise ValueError(f"--watchdog-periods {self.periods}: must be >= 1")
        if not self.give_up_s > self.periods * self.period_s:
            raise ValueError(f"--give-up-s {self.give_up_s}: must exceed the watchdog's "
                             f"{self.periods * self.period_s:.3f} s")

    @property
    def timeout_s(self) -> float:
        return self.periods * self.period_s

    def fed(self, trial_t_s: float) -> None:
        """A usable message arrived now (at trial time ``trial_t_s``)."""
        now = time.monotonic()
        if self.tripped:
            self.tripped = False
            self.events.append({"event": f"{self.what} back", "wall_s": now - self._t0,
                                "t_s": trial_t_s, "silent_s": now - self._last_s})
        self._last_s = now

    def silent_s(self) -> float:
        return time.monotonic() - self._last_s

    def check(self, trial_t_s: float) -> bool:
        """Trip when silent too long (logged once per silence). Returns ``tripped``."""
        if not self.tripped and self.silent_s() > self.timeout_s:
            self.tripped = True
            self.events.append({"event": f"{self.what} lost", "wall_s": time.monotonic()
                                - self._t0, "t_s": trial_t_s, "silent_s": self.silent_s()})
        return self.tripped

    def gone(self) -> bool:
        return self.silent_s() > self.give_up_s
