"""Control deadlines of a loop that runs against the wall clock (live play, the hardware
bridge): each tick should start one period after the previous deadline. A tick that starts
later than its deadline plus a tolerance is an overrun; ``max_consecutive_misses`` in a row
trip a safe stop (``fourarm.strategies.safety.DEADLINE_MISSES``), as a missed FRI or libfranka
cycle would.

The simulated trials do not run against a clock (they are faster than real time and
deterministic), so only the wall-clock loops use this.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class DeadlineMonitor:
    """Counts overruns of a periodic loop. ``period_s`` the control period (s);
    ``tolerance_s`` the lateness allowed before a tick counts as missed (default: a fifth of
    the period); ``max_consecutive_misses`` misses in a row make :attr:`tripped` True.
    ``follow``: the loop does not keep its own schedule but follows another clock (the bridge's
    controller ticks when the devices' state arrives): each deadline is one period after the
    last tick, so a tick is missed when it comes more than a period plus the tolerance after
    the one before."""

    period_s: float
    max_consecutive_misses: int = 10
    tolerance_s: float | None = None
    follow: bool = False
    ticks: int = 0
    overruns: int = 0
    consecutive: int = 0
    longest_run: int = 0
    tripped: bool = False
    _last_s: float | None = None
    _deadline_s: float | None = None
    _periods: list = field(default_factory=list)

    def __post_init__(self):
        if not self.period_s > 0:
            raise ValueError(f"period_s = {self.period_s!r}: must be > 0")
        if self.max_consecutive_misses < 1:
            raise ValueError("max_consecutive_misses must be >= 1")
        if self.tolerance_s is None:
            self.tolerance_s = 0.2 * self.period_s

    def tick(self, now_s: float) -> bool:
        """A tick starts at ``now_s`` (a monotonic clock, s). Returns True when it missed its
        deadline. The next deadline is one period after this one (a late tick does not
        shift the schedule), or one period from now when the loop fell more than a period
        behind (it skips, as a real-time loop must, rather than racing to catch up)."""
        missed = False
        if self._deadline_s is None:
            self._deadline_s = now_s
        else:
            self._periods.append(now_s - self._last_s)
            missed = now_s > self._deadline_s + self.tolerance_s
        self._last_s = now_s
        self.ticks += 1
        if missed:
            self.overruns += 1
            self.consecutive += 1
            self.longest_run = max(self.longest_run, self.consecutive)
            if self.consecutive >= self.max_consecutive_misses:
                self.tripped = True
        else:
            self.consecutive = 0
        self._deadline_s += self.period_s
        if self.follow or now_s > self._deadline_s:
            self._deadline_s = now_s + self.period_s
        return missed

    def next_deadline_s(self) -> float | None:
        """When the next tick should start (sleep until then)."""
        return self._deadline_s

    def summary(self) -> dict:
        """Ticks, overruns, the longest run of misses, whether it tripped, and the period's
        p50 / p99 / max (ms)."""
        p = np.asarray(self._periods, dtype=float) * 1e3
        stats = ({"period_p50_ms": float(np.percentile(p, 50)),
                  "period_p99_ms": float(np.percentile(p, 99)), "period_max_ms": float(p.max())}
                 if p.size else {"period_p50_ms": None, "period_p99_ms": None,
                                 "period_max_ms": None})
        return {"ticks": self.ticks, "overruns": self.overruns,
                "longest_miss_run": self.longest_run, "tripped": self.tripped, **stats}
