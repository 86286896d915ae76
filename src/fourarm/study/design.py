"""Study design: participants x strategies in a counterbalanced order (balanced Latin square)."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from fourarm.errors import ConfigError
from fourarm.operator.population import participant_label
from fourarm.params import STRATEGIES

# the columns of metrics.csv (one row per scored trial)
METRIC_COLUMNS = (
    ["participant", "strategy", "order", "seed", "subtasks_completed"]
    + [f"efficiency_{k}" for k in range(1, 9)]
    + [f"subtask_time_{k}_s" for k in range(1, 9)]
    + ["falls", "total_time_s", "success", "force_mean_left_n", "force_mean_right_n",
       "force_std_left_n", "force_std_right_n", "foot_effort_integral_s", "peak_fatigue",
       "mode_switches_seen", "faulted", "delay_s", "tanks", "energy_robots_out_j",
       "energy_robots_in_j", "energy_platforms_out_j", "energy_platforms_in_j"]
)


class Conditions(NamedTuple):
    """The network delays (s, each way) x passivity layer (off/on) a study crosses with its
    strategies; one condition (no delay, tanks off) by default."""

    delays: tuple = (0.0,)
    tanks: tuple = (False,)


BASELINE = Conditions()  # no delay, tanks off


@dataclass(frozen=True)
class TrialSpec:
    participant: str
    participant_index: int
    strategy: str
    order: int  # 1-based position in the participant's sequence
    seed: int
    training: bool = False
    delay_s: float = 0.0  # network delay each way ([delay]; issue 16)
    tanks: bool = False  # the passivity layer ([passivity] energy_tanks)

    @property
    def key(self) -> str:
        tag = "_training" if self.training else ""
        if self.delay_s:
            tag += f"_d{round(self.delay_s * 1000)}ms"
        if self.tanks:
            tag += "_tanks"
        return f"{self.participant}_{self.strategy}{tag}"

    @property
    def condition(self) -> str:
        """The delay and tanks condition, e.g. 'delay 0.2 s, tanks on'."""
        return f"delay {self.delay_s:g} s, tanks {'on' if self.tanks else 'off'}"


def balanced_latin_square(n: int) -> list[list[int]]:
    """Williams design: each condition follows each other equally often (n even) — rows are
    orders, entries condition indices."""
    first = [0]
    lo, hi = 1, n - 1
    for k in range(1, n):
        first.append(lo if k % 2 == 1 else hi)
        if k % 2 == 1:
            lo += 1
        else:
            hi -= 1
    rows = [[(c + r) % n for c in first] for r in range(n)]
    if n % 2 == 1:
        rows += [list(reversed(r)) for r in rows]
    return rows


def parse_strategies(text: str) -> list[str]:
    items = [s.strip() for s in text.split(",") if s.strip()]
    bad = [s for s in items if s not in STRATEGIES]
    if bad or not items or len(set(items)) != len(items):
        raise ConfigError(f"--strategies {text!r}: expected a comma list of distinct "
                          f"{', '.join(STRATEGIES)}")
    return items


def parse_delays(text: str) -> list[float]:
    """``--delays 0,0.05,0.1,0.2``: distinct delays each way, in [0, 0.5] s."""
    try:
        items = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        items = []
    if not items or len(set(items)) != len(items) or any(not 0 <= d <= 0.5 for d in items):
        raise ConfigError(f"--delays {text!r}: expected a comma list of distinct delays in "
                          "[0, 0.5] s, e.g. 0,0.05,0.1,0.2")
    return items


def parse_tanks(text: str) -> list[bool]:
    """``--tanks off,on``."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items or any(t not in ("off", "on") for t in items) or len(set(items)) != len(items):
        raise ConfigError(f"--tanks {text!r}: expected off, on or off,on")
    return [t == "on" for t in items]


def make_design(n_participants: int, strategies: list[str], seed: int,
                training: bool = False, conditions: Conditions = BASELINE
                ) -> list[TrialSpec]:
    """Each participant gets a row of the balanced Latin square (strategy labels shuffled once,
    seeded); trial seeds are derived from the study seed, participant and strategy. With
    several ``conditions`` (delays x tanks), each strategy's trials run every condition in
    turn with the same seed (common random numbers: the conditions differ only by the
    condition)."""
    rng = np.random.default_rng([seed, 4242])
    labels = list(rng.permutation(strategies))
    square = balanced_latin_square(len(labels))
    pairs = [(float(d), bool(t)) for d in conditions.delays for t in conditions.tanks]
    specs = []
    for p in range(n_participants):
        row = square[p % len(square)]
        order = 0
        for c in row:
            s = labels[c]
            base = seed * 100_003 + p * 101 + STRATEGIES.index(s) * 7
            for d, t in pairs:
                order += 1
                if training:
                    specs.append(TrialSpec(participant_label(p), p, s, order, base + 50_000,
                                           True, d, t))
                specs.append(TrialSpec(participant_label(p), p, s, order, base, False, d, t))
    return specs


def write_design(specs: list[TrialSpec], path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["participant", "strategy", "order", "seed", "training", "delay_s", "tanks"])
        for s in specs:
            w.writerow([s.participant, s.strategy, s.order, s.seed, int(s.training),
                        f"{s.delay_s:g}", int(s.tanks)])
    tmp.replace(path)
