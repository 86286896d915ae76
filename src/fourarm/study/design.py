"""Study design: participants x strategies in a counterbalanced order (balanced Latin square)."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fourarm.errors import ConfigError
from fourarm.operator.population import participant_label
from fourarm.params import STRATEGIES


@dataclass(frozen=True)
class TrialSpec:
    participant: str
    participant_index: int
    strategy: str
    order: int  # 1-based position in the participant's sequence
    seed: int
    training: bool = False

    @property
    def key(self) -> str:
        tag = "_training" if self.training else ""
        return f"{self.participant}_{self.strategy}{tag}"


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


def make_design(n_participants: int, strategies: list[str], seed: int,
                training: bool = False) -> list[TrialSpec]:
    """Each participant gets a row of the balanced Latin square (strategy labels shuffled once,
    seeded); trial seeds are derived from the study seed, participant and strategy."""
    rng = np.random.default_rng([seed, 4242])
    labels = list(rng.permutation(strategies))
    square = balanced_latin_square(len(labels))
    specs = []
    for p in range(n_participants):
        row = square[p % len(square)]
        for order, c in enumerate(row, start=1):
            s = labels[c]
            base = seed * 100_003 + p * 101 + STRATEGIES.index(s) * 7
            if training:
                specs.append(TrialSpec(participant_label(p), p, s, order, base + 50_000,
                                       True))
            specs.append(TrialSpec(participant_label(p), p, s, order, base))
    return specs


def write_design(specs: list[TrialSpec], path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["participant", "strategy", "order", "seed", "training"])
        for s in specs:
            w.writerow([s.participant, s.strategy, s.order, s.seed, int(s.training)])
    tmp.replace(path)
