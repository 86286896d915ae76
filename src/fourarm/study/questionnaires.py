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


def read_answers(path: Path) -> pd.DataFrame:
    try:
        df = pd.read_csv(path)
    except (OSError, pd.errors.ParserError) as exc:
        raise ConfigError(f"--questionnaires {path}: cannot read ({exc})") from None
    missing = [c for c in ["participant", "strategy", *ITEM_COLUMNS] if c not in df.columns]
    if missing:
        raise ConfigError(f"--questionnaires {path}: missing columns {', '.join(missing[:5])}"
                          + (" ..." if len(missing) > 5 else ""))
    vals = df[ITEM_COLUMNS]
    bad = ~vals.isin([1, 2, 3, 4, 5]) & vals.notna()
    if bad.any().any():
        col = bad.any()[bad.any()].index[0]
        row = int(bad[col].to_numpy().nonzero()[0][0]) + 2
        raise ConfigError(f"--questionnaires {path}: {col} on line {row} = "
                          f"{df.loc[row - 2, col]!r}, expected 1-5")
    return df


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
