"""Questionnaires of real participants: NASA-TLX (§3.2) and Hoffman's fluency scales (Figure 9).

CSV of answers, one row per participant and strategy, 5-point Likert (1 = strong disagreement,
5 = strong agreement), columns::

    participant, strategy,
    tlx_performance, tlx_effort, tlx_frustration, tlx_mental, tlx_physical, tlx_temporal,
    ease_1 ... ease_17, usefulness_1, predictability_1, fluency_1, fluency_2, trust_1, trust_2,
    goal_1, intelligence_1 ... intelligence_4, satisfaction_1 ... satisfaction_4

Scores: each scale is the mean of its items; item 2 of Ease of Use is reverse-scored (6 - x).
Cronbach's alpha (pingouin) is reported for each multi-item scale. No package scores these
questionnaires; this module is the project's own scorer.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pandas as pd

from fourarm.errors import ConfigError
from fourarm.textfile import read_text

TLX = ["tlx_performance", "tlx_effort", "tlx_frustration", "tlx_mental", "tlx_physical",
       "tlx_temporal"]
FLUENCY_SCALES = {
    "ease_of_use": [f"ease_{k}" for k in range(1, 18)],
    "usefulness": ["usefulness_1"],
    "predictability": ["predictability_1"],
    "fluency": ["fluency_1", "fluency_2"],
    "trust": ["trust_1", "trust_2"],
    "goal_perception": ["goal_1"],
    "robot_intelligence": [f"intelligence_{k}" for k in range(1, 5)],
    "satisfaction": [f"satisfaction_{k}" for k in range(1, 5)],
}
REVERSED = {"ease_2"}
ITEM_COLUMNS = TLX + [c for items in FLUENCY_SCALES.values() for c in items]


def write_template(path: Path, participants: list[str], strategies: list[str]) -> None:
    with Path(path).open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["participant", "strategy", *ITEM_COLUMNS])
        for p in participants:
            for s in strategies:
                w.writerow([p, s, *[""] * len(ITEM_COLUMNS)])


def _parse_item(text: str) -> float:
    """A Likert answer: '' -> NaN (not answered), '1'..'5' (or '3.0') -> the number; anything
    else raises ValueError."""
    t = text.strip()
    if not t:
        return np.nan
    v = float(t)
    if v not in (1.0, 2.0, 3.0, 4.0, 5.0):
        raise ValueError(t)
    return v


def read_answers(path: Path, participants: list[str] | None = None,
                 strategies: list[str] | None = None) -> pd.DataFrame:
    """The answers CSV as a table (items as floats, NaN where not answered). Raises
    ConfigError with the file's line number for: an unreadable, binary, empty or header-only
    file; missing or repeated columns; a value that is not 1-5; a participant or strategy that
    is not in the study (when ``participants`` / ``strategies`` are given; strategies are
    case-sensitive: 'u+f' is not 'U+F'); a row with no answer at all (an unfilled template);
    the same participant and strategy answered twice (identical or not)."""
    what = f"--questionnaires {path}"
    text = read_text(path, what, "a CSV table")
    reader = csv.reader(text.splitlines())
    header = next(reader, None)
    if not header or not any(h.strip() for h in header):
        raise ConfigError(f"{what}: empty file (expected a header line and one row per "
                          "participant and strategy)")
    header = [h.strip() for h in header]
    repeated = sorted({h for h in header if header.count(h) > 1})
    if repeated:
        raise ConfigError(f"{what}: column {repeated[0]} appears twice in the header")
    need = ["participant", "strategy", *ITEM_COLUMNS]
    missing = [c for c in need if c not in header]
    if missing:
        raise ConfigError(f"{what}: missing columns {', '.join(missing[:5])}"
                          + (" ..." if len(missing) > 5 else ""))
    col = {c: header.index(c) for c in need}
    rows, seen = [], {}
    for cells in reader:
        line = reader.line_num
        if not any(c.strip() for c in cells):
            continue  # a blank line
        cells = cells + [""] * (len(header) - len(cells))
        pid, strat = cells[col["participant"]].strip(), cells[col["strategy"]].strip()
        if participants is not None and pid not in participants:
            raise ConfigError(f"{what}: line {line}: participant {pid!r} is not in this study "
                              f"({participants[0]}..{participants[-1]})")
        if strategies is not None and strat not in strategies:
            raise ConfigError(f"{what}: line {line}: strategy {strat!r} is not one of "
                              f"{', '.join(strategies)} (case matters)")
        values = []
        for c in ITEM_COLUMNS:
            try:
                values.append(_parse_item(cells[col[c]]))
            except ValueError:
                raise ConfigError(f"{what}: {c} on line {line} = {cells[col[c]].strip()!r}, "
                                  "expected 1-5") from None
        if all(np.isnan(v) for v in values):
            raise ConfigError(f"{what}: line {line} ({pid}, {strat}) has no answer at all "
                              "(an unfilled template row?)")
        key = (pid, strat)
        if key in seen:
            first, old = seen[key]
            same = all((np.isnan(a) and np.isnan(b)) or a == b for a, b in zip(old, values,
                                                                                strict=True))
            kind = "repeats" if same else "contradicts"
            raise ConfigError(f"{what}: line {line} {kind} line {first} ({pid}, {strat}); "
                              "keep one row per participant and strategy")
        seen[key] = (line, values)
        rows.append([pid, strat, *values])
    if not rows:
        raise ConfigError(f"{what}: a header but no answers")
    return pd.DataFrame(rows, columns=["participant", "strategy", *ITEM_COLUMNS])


def score(df: pd.DataFrame) -> tuple[pd.DataFrame, dict]:
    """(scores per participant x strategy, Cronbach's alpha per multi-item scale)."""
    import pingouin as pg

    items = df[ITEM_COLUMNS].astype(float).copy()
    for c in REVERSED:
        items[c] = 6.0 - items[c]
    out = df[["participant", "strategy"]].copy()
    for c in TLX:
        out[c] = items[c]
    alphas = {}
    for scale, cols in FLUENCY_SCALES.items():
        out[scale] = items[cols].mean(axis=1)
        if len(cols) > 1:
            a, ci = pg.cronbach_alpha(data=items[cols])
            alphas[scale] = {"alpha": float(a) if np.isfinite(a) else None,
                             "ci95": [float(x) for x in ci]}
    return out, alphas


SCORE_COLUMNS = TLX + list(FLUENCY_SCALES)
