"""A study across network delays and the passivity layer (``fourarm study --delays ...
--tanks off,on``, issue 16): per strategy x delay x tanks the task outcome and the energy the
controllers delivered, the figures, and one trial's tank levels.

The paper's statistics (Study I / II) stay on one condition, the baseline (no delay, tanks
off, when the study has it); the conditions are compared descriptively (means over the
virtual participants, with the spread), the same seeds in every condition.
"""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np
import pandas as pd

OUTCOMES = (("success", "success β_T"), ("falls", "falls N_f"),
            ("subtasks_completed", "sub-tasks completed"))
LIMITS = ("These are virtual participants, not people: a model of a person's feet, perception "
          "and fatigue that plans from what it perceives; it does not learn to anticipate a "
          "delay as people do, and its legs are the model's. The network is the loop's model "
          "(fixed delay each way, optional jitter and loss), the tank law is a discrete "
          "estimate (the power of a period from its first sample). The figures show what the "
          "physics and this model produce, not what the paper's participants would do.")


def has_conditions(df: pd.DataFrame) -> bool:
    return "delay_s" in df and "tanks" in df and len(_conditions(df)) > 1


def _tanks_on(df: pd.DataFrame) -> pd.Series:
    return df["tanks"].astype(str).str.lower().isin(("true", "1"))


def _conditions(df: pd.DataFrame) -> list[tuple[float, bool]]:
    pairs = {(float(d), bool(t)) for d, t in zip(df["delay_s"], _tanks_on(df), strict=True)}
    return sorted(pairs)


def baseline(df: pd.DataFrame) -> pd.DataFrame:
    """The rows of the baseline condition: no delay with tanks off if there, else the first
    condition (the paper's statistics run on these)."""
    if "delay_s" not in df or "tanks" not in df:
        return df
    d0, t0 = (0.0, False) if (0.0, False) in _conditions(df) else _conditions(df)[0]
    return df[(df["delay_s"].astype(float) == d0) & (_tanks_on(df) == t0)]


def condition_table(df: pd.DataFrame, strategies: list[str]) -> list[dict]:
    """Per strategy x delay x tanks: means (and standard deviations) of the outcomes and of
    the controllers' delivered energy."""
    rows = []
    on = _tanks_on(df)
    for s in strategies:
        for d, t in _conditions(df):
            g = df[(df["strategy"] == s) & (df["delay_s"].astype(float) == d) & (on == t)]
            if g.empty:
                continue
            row = {"strategy": s, "delay_s": d, "tanks": t, "n": int(len(g))}
            for col, _ in OUTCOMES:
                row[col] = float(g[col].mean())
                row[f"{col}_sd"] = float(g[col].std(ddof=1)) if len(g) > 1 else None
            for col in ("energy_robots_out_j", "energy_platforms_out_j",
                        "energy_platforms_in_j"):
                row[col] = float(g[col].mean()) if col in g else None
            pin = row.get("energy_platforms_in_j") or 0.0
            row["energy_platforms_net_j"] = (row["energy_platforms_out_j"] or 0.0) - pin
            row["faulted"] = int(g["faulted"].astype(str).str.lower().eq("true").sum()) \
                if "faulted" in g else 0
            rows.append(row)
    return rows


def figures(table: list[dict], strategies: list[str], figs: Path) -> list[Path]:
    """Success, falls, completion and the platforms' net delivered energy against the delay,
    one line per strategy, tanks off solid and on dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    df = pd.DataFrame(table)
    made = []
    panels = [*OUTCOMES, ("energy_platforms_net_j",
                          "net energy the platforms gave the feet (J)")]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.6))
    for ax, (col, label) in zip(axes, panels, strict=True):
        for n, s in enumerate(strategies):
            for t, style in ((False, "-"), (True, "--")):
                g = df[(df["strategy"] == s) & (df["tanks"] == t)].sort_values("delay_s")
                if not g.empty:
                    ax.plot(g["delay_s"], g[col], style, marker="o", color=f"C{n}",
                            label=f"{s}, tanks {'on' if t else 'off'}")
        ax.set_xlabel("delay each way (s)")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Delay and energy tanks (virtual participants; means over participants)")
    fig.tight_layout()
    path = figs / "fig16_delay.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    made.append(path)
    return made


def tank_figure(out: Path, df: pd.DataFrame, figs: Path) -> tuple[Path | None, str]:
    """One trial's four tank levels over time: the first participant's trial at the largest
    delay with tanks on."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pyarrow.parquet as pq

    on = df[_tanks_on(df)]
    if on.empty:
        return None, ""
    r = on.sort_values(["delay_s", "participant"], ascending=[False, True]).iloc[0]
    delay = float(r["delay_s"])
    key = f"{r['participant']}_{r['strategy']}" + (f"_d{round(delay * 1000)}ms" if delay
                                                    else "") + "_tanks"
    path = Path(out) / "trials" / key / "trial.parquet"
    if not path.is_file():
        return None, key
    cols = ["t_s"] + [f"tank_{p}_{s}_j" for p in ("robot", "platform") for s in ("left",
                                                                                 "right")]
    log = pq.read_table(path, columns=cols).to_pydict()
    fig, ax = plt.subplots(figsize=(9, 3.4))
    t = np.asarray(log["t_s"])
    for c in cols[1:]:
        ax.plot(t, log[c], label=c.removeprefix("tank_").removesuffix("_j").replace("_", " "))
    ax.set_xlabel("t (s)")
    ax.set_ylabel("tank energy (J)")
    ax.set_title(f"Energy tanks of trial {key}")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fpath = figs / "fig17_tanks.png"
    fig.savefig(fpath, dpi=110)
    plt.close(fig)
    return fpath, key


def html_section(table: list[dict], tank_key: str) -> str:
    """The report's section on delays and tanks (the figures are embedded with the rest)."""
    def f(v, nd=2):
        return "–" if v is None else f"{v:.{nd}f}"

    rows = "".join(
        f"<tr><td>{html.escape(r['strategy'])}</td><td>{r['delay_s']:g}</td>"
        f"<td>{'on' if r['tanks'] else 'off'}</td><td>{r['n']}</td><td>{f(r['success'], 3)}"
        f"</td><td>{f(r['falls'])}</td><td>{f(r['subtasks_completed'])}</td>"
        f"<td>{f(r['energy_robots_out_j'], 1)}</td><td>{f(r['energy_platforms_out_j'], 1)}</td>"
        f"<td>{f(r['energy_platforms_net_j'], 1)}</td><td>{r['faulted']}</td></tr>"
        for r in table)
    return ("<h2>Delay and energy tanks</h2><p>Each strategy under a network delay each way, "
            "without and with the passivity layer's four tanks; means over the virtual "
            "participants, the same seeds in every condition. Energy: what the controllers "
            "delivered through their ports (J); the platforms' net is what they gave the feet "
            "minus what the feet put in (a passive rendering from rest keeps it within its "
            "store). The statistics above use the baseline condition only."
            f"{' Tank levels over time: trial ' + html.escape(tank_key) + '.' if tank_key else ''}"
            "</p><table><tr><th>strategy</th><th>delay s</th><th>tanks</th><th>n</th>"
            "<th>success</th><th>falls</th><th>sub-tasks</th><th>robots out J</th>"
            "<th>platforms out J</th><th>platforms net J</th><th>safe stops</th></tr>"
            f"{rows}</table><p><em>Limits.</em> {html.escape(LIMITS)}</p>")
