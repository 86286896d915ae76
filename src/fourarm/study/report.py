"""Figures (analogs of the paper's Figures 11-14) and a self-contained ``report.html``."""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import numpy as np
import pandas as pd

STRATEGY_COLOURS = {"U": "#e07b39", "U+F": "#d9b21f", "C": "#3a9a5b", "C+F": "#3b6fb6"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _boxes(ax, df, metric, strategies, study_i):
    data = [df.loc[df.strategy == s, metric].dropna().to_numpy(float) for s in strategies]
    ax.boxplot(data, widths=0.5, showfliers=False)
    rng = np.random.default_rng(0)
    for k, (s, v) in enumerate(zip(strategies, data, strict=True), start=1):
        ax.scatter(k + rng.uniform(-0.12, 0.12, v.size), v, s=12,
                   color=STRATEGY_COLOURS.get(s, "k"), zorder=3)
    ax.set_xticks(range(1, len(strategies) + 1), strategies)
    res = study_i.get(metric, {})
    pairs = [pr for pr in res.get("posthoc", {}).get("pairs", [])
             if pr.get("p") is not None and pr["p"] < 0.05] if res.get("significant") else []
    top = max([v.max() for v in data if v.size] + [1e-9])
    for n, pr in enumerate(pairs):
        a, b = strategies.index(pr["a"]) + 1, strategies.index(pr["b"]) + 1
        y = top * (1.08 + 0.09 * n)
        ax.plot([a, a, b, b], [y * 0.98, y, y, y * 0.98], color="k", lw=0.8)
        ax.text((a + b) / 2, y, "*", ha="center", va="bottom")
    ax.set_title(metric.replace("_", " "), fontsize=9)


def figure_11(df, strategies, stats, path):
    plt = _plt()
    metrics = [f"efficiency_{k}" for k in range(1, 9)] + ["falls", "subtasks_completed",
                                                            "success"]
    fig, axes = plt.subplots(3, 4, figsize=(13, 8.5))
    for ax, m in zip(axes.flat, metrics, strict=False):
        _boxes(ax, df, m, strategies, stats["study_I"])
    axes.flat[-1].axis("off")
    fig.suptitle("Efficiency per sub-task, falls, completeness and success per strategy "
                 "(Figure 11 analog; * significant post-hoc pair)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def figure_12(df, strategies, stats, path):
    plt = _plt()
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.6))
    for ax, m in zip(axes, ["force_mean_left_n", "force_mean_right_n", "force_std_left_n",
                            "force_std_right_n"], strict=True):
        _boxes(ax, df, m, strategies, stats["study_I"])
        ax.set_ylabel("N")
    fig.suptitle("Grasp force mean and standard deviation per arm (Figure 12 analog)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def figure_13(stats, path):
    plt = _plt()
    rows = [(m, r["coefficients"]) for m, r in stats["study_II"].items() if "coefficients" in r]
    fig, ax = plt.subplots(figsize=(9, 0.35 * max(len(rows), 4) + 1.5))
    for k, (_m, c) in enumerate(rows):
        scale = max(abs(c["kappa"]), 1e-9)
        ax.scatter(c["gamma_CA"]["C"] / scale, k, marker="o", color="#3a9a5b",
                   label="γ CA (C)" if k == 0 else None)
        ax.scatter(c["gamma_FA"]["w.F"] / scale, k, marker="s", color="#3b6fb6",
                   label="γ FA (w.F)" if k == 0 else None)
        ax.scatter(c["gamma_CAxFA"]["C*w.F"] / scale, k, marker="^", color="#b33",
                   label="γ CA*FA (C, w.F)" if k == 0 else None)
    ax.axvline(0, color="k", lw=0.6)
    ax.set_yticks(range(len(rows)), [m for m, _ in rows], fontsize=8)
    ax.set_xlabel("coefficient / |κ| (the other levels are the negatives, eq. 30)")
    if rows:
        ax.legend(fontsize=8, loc="lower right")
    ax.set_title("Constant-coefficient model, eqs. 29-30 (Figure 13 analog)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def figure_14(stats, path):
    plt = _plt()
    rows = [(m, r["friedman"]) for m, r in stats["study_II"].items() if "friedman" in r]
    fig, ax = plt.subplots(figsize=(9, 0.35 * max(len(rows), 4) + 1.5))
    for k, (_m, fr) in enumerate(rows):
        for dx, factor, colour in ((-0.15, "CA", "#3a9a5b"), (0.15, "FA", "#3b6fb6")):
            f = fr[factor]
            sig = f["p"] is not None and f["p"] < 0.05
            ax.barh(k + dx, f["sign"] * (1 if sig else 0.4), height=0.28, color=colour,
                    alpha=1.0 if sig else 0.35, label=factor if k == 0 else None)
    ax.axvline(0, color="k", lw=0.6)
    ax.set_yticks(range(len(rows)), [m for m, _ in rows], fontsize=8)
    ax.set_xlabel("sign of the effect of adding the assistance (full bar: Friedman p < 0.05)")
    if rows:
        ax.legend(fontsize=8)
    ax.set_title("Friedman test per assistance factor (Figure 14 analog)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def representative_trials(df: pd.DataFrame, strategies) -> dict:
    """The rule for the Figure 8 analogs: per strategy, the trial whose success beta_T is
    nearest the strategy's median (ties: the first participant in the design). Returns
    {strategy: (participant, success, median)}."""
    out = {}
    for s in strategies:
        d = df[df["strategy"] == s].sort_values("participant")
        if d.empty:
            continue
        med = float(d["success"].median())
        gap = np.abs(d["success"].to_numpy() - med)
        row = d.iloc[int(np.nonzero(gap <= gap.min() + 1e-12)[0][0])]  # ties: the first
        out[s] = (str(row["participant"]), float(row["success"]), med)
    return out


def figure_8_representatives(out: Path, df: pd.DataFrame, strategies, figs: Path) -> dict:
    """One Figure 8 analog per strategy (:func:`representative_trials`), falls marked; the
    files ``figures/fig08_<n>_<strategy>.png``. Returns the choice made per strategy."""
    import pyarrow.parquet as pq

    from fourarm.params import load_params
    from fourarm.task.monitor import fall_times, geometry_from_params
    from fourarm.trial.files import plot_forces_log

    chosen = representative_trials(df, strategies)
    for n, (s, (who, beta, med)) in enumerate(chosen.items(), start=1):
        d = out / "trials" / f"{who}_{s}"
        log = pq.read_table(d / "trial.parquet").to_pydict()
        m = json.loads((d / "metrics.json").read_text())
        if "fall_times_s" not in m:  # a trial written before fall times were recorded
            m["fall_times_s"] = fall_times(log, geometry_from_params(load_params(strategy=s)))
        title = (f"Strategy {s}: {who} (success {beta:.3f}, the strategy's median "
                 f"{med:.3f}); {m['falls']} falls (red) — Figure 8 analog")
        name = f"fig08_{n}_{s.replace('+', 'p')}.png"  # in the design's strategy order
        plot_forces_log(log, figs / name, title, m["fall_times_s"])
    return chosen


def failed_trials(out: Path) -> list[tuple[str, str]]:
    """(trial key, reason) of every trial folder holding ``failed.json``."""
    rows = []
    for f in sorted((Path(out) / "trials").glob("*/failed.json")):
        try:
            info = json.loads(f.read_text())
            reason = str(info.get("error", "no reason recorded"))
        except (OSError, ValueError):
            reason = "failed.json unreadable"
        rows.append((f.parent.name, reason))
    return rows


def faulted_trials(df) -> list[dict]:
    """Scored trials in which the robots went to a safe stop (``metrics.csv`` column
    ``faulted``), with the reason from their ``metrics.json``."""
    if "faulted" not in df:
        return []
    rows = []
    for _, r in df[df["faulted"].astype(str).str.lower() == "true"].iterrows():
        key = f"{r['participant']}_{r['strategy']}"
        reason = "safe stop"
        f = Path(df.attrs.get("out", ".")) / "trials" / key / "metrics.json"
        try:
            m = json.loads(f.read_text())
            reason = f"safe stop at {m['fault_t_s']:.2f} s: {m['fault_reason']}"
        except (OSError, ValueError, KeyError, TypeError):
            pass
        rows.append({"trial": key, "reason": reason})
    return rows


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(path.stem)}" src="data:image/png;base64,{data}">'


def _fmt(v, nd=3):
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{nd}g}" if abs(v) < 1e-3 and v != 0 else f"{v:.{nd}f}"
    return html.escape(str(v))


def load_study(out: Path):
    """(study.json, metrics.csv as a DataFrame) of a study folder; ConfigError (one line)
    when either is missing, damaged, empty or lacks the expected columns."""
    from fourarm.errors import ConfigError
    from fourarm.study.design import METRIC_COLUMNS
    from fourarm.trial.folder import read_json

    out = Path(out)
    cfg, why = read_json(out / "study.json")
    if why or not isinstance(cfg, dict) or not isinstance(cfg.get("strategies"), list):
        raise ConfigError(f"{out}: not a study folder ({why or 'study.json malformed'})")
    path = out / "metrics.csv"
    if not path.is_file():
        raise ConfigError(f"{out}: no metrics.csv (run or resume the study first)")
    try:
        df = pd.read_csv(path)
    except (pd.errors.EmptyDataError, pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: empty or not a CSV table ({type(exc).__name__}); "
                          "rebuild it with fourarm study --resume") from None
    missing = [c for c in METRIC_COLUMNS if c not in df.columns and c != "faulted"]
    if missing:
        raise ConfigError(f"{path}: lacks the columns {', '.join(missing[:4])}; rebuild it with "
                          "fourarm study --resume")
    if df.empty:
        raise ConfigError(f"{path}: no scored trial to report")
    return cfg, df


def build_report(out: Path, questionnaires: Path | None = None) -> dict:
    """Statistics, figures and report.html of the study in ``out``."""
    from fourarm.study import conditions
    from fourarm.study.stats import analyse

    out = Path(out)
    cfg, df_all = load_study(out)
    strategies = cfg["strategies"]
    df = conditions.baseline(df_all)  # the paper's statistics: one condition
    stats = analyse(df, strategies)
    stats["participants"] = {"kind": "virtual", "model": cfg.get("participant_model"),
                             "model_version": cfg.get("participant_model_version"),
                             "n": int(df["participant"].nunique())}
    if questionnaires is not None:
        from fourarm.operator.population import participant_label
        from fourarm.study.questionnaires import SCORE_COLUMNS, read_answers, score
        from fourarm.study.stats import study_one, study_two

        parts = [participant_label(k) for k in range(int(cfg.get("participants", 0)))]
        scores, alphas = score(read_answers(questionnaires, parts or None, strategies))

        stats["questionnaires"] = {"cronbach_alpha": alphas, "study_I": {}, "study_II": {}}
        for c in SCORE_COLUMNS:
            stats["questionnaires"]["study_I"][c] = study_one(scores, c, strategies)
            if set(strategies) == {"U", "U+F", "C", "C+F"}:
                stats["questionnaires"]["study_II"][c] = study_two(scores, c)
        stats["participants"]["kind"] = "real (questionnaires) + logs"
    figs = out / "figures"
    figs.mkdir(exist_ok=True)
    for old in figs.glob("fig08_*.png"):
        old.unlink()
    stats["figure_8_trials"] = {s: {"participant": w, "success": b, "median_success": m}
                                for s, (w, b, m) in
                                figure_8_representatives(out, df, strategies, figs).items()}
    stats["failed_trials"] = [{"trial": k, "reason": r} for k, r in failed_trials(out)]
    df.attrs["out"] = str(out)
    stats["faulted_trials"] = faulted_trials(df)
    (out / "stats.json").write_text(json.dumps(stats, indent=2) + "\n")
    cond_html = ""
    for old in figs.glob("fig1[67]_*.png"):
        old.unlink()
    if conditions.has_conditions(df_all):
        table = conditions.condition_table(df_all, strategies)
        conditions.figures(table, strategies, figs)
        _, tank_key = conditions.tank_figure(out, df_all, figs)
        stats["conditions"] = {"table": table, "tank_trial": tank_key,
                               "baseline": "no delay, tanks off (statistics above)",
                               "limits": conditions.LIMITS}
        cond_html = conditions.html_section(table, tank_key)
        (out / "stats.json").write_text(json.dumps(stats, indent=2) + "\n")
    figure_11(df, strategies, stats, figs / "fig11_task.png")
    figure_12(df, strategies, stats, figs / "fig12_forces.png")
    if stats["study_II"]:
        figure_13(stats, figs / "fig13_coefficients.png")
        figure_14(stats, figs / "fig14_friedman.png")
    _write_html(out, cfg, df, stats, figs, cond_html)
    return stats


def _write_html(out, cfg, df, stats, figs, cond_html=""):
    from fourarm import __version__

    p = stats["participants"]
    who = (f"{p['n']} virtual participants, model <b>{html.escape(str(p['model']))}</b> "
           f"version {html.escape(str(p['model_version']))} — a model of people, not people"
           if p["kind"] == "virtual" else f"{p['n']} participants ({html.escape(p['kind'])})")
    rows1 = []
    for m, r in stats["study_I"].items():
        pairs = ", ".join(f"{q['a']}–{q['b']} p={_fmt(q['p'])}"
                          for q in r.get("posthoc", {}).get("pairs", [])
                          if q.get("p") is not None and q["p"] < 0.05)
        rows1.append(f"<tr><td>{m}</td><td>{_fmt(r.get('normal'))}</td>"
                     f"<td>{html.escape(r.get('test', ''))}</td><td>{_fmt(r.get('statistic'))}"
                     f"</td><td>{_fmt(r.get('p'))}</td><td>{html.escape(pairs)}</td></tr>")
    rows2 = []
    for m, r in stats["study_II"].items():
        eff = r.get("anova", {}).get("effects", {})
        fr = r.get("friedman", {})
        cells = "".join(f"<td>F={_fmt(eff.get(k, {}).get('F'))}, p={_fmt(eff.get(k, {}).get('p'))}"
                        f"</td>" for k in ("CA", "FA", "CA*FA"))
        frc = "".join(f"<td>Q={_fmt(fr.get(k, {}).get('Q'))}, p={_fmt(fr.get(k, {}).get('p'))}, "
                      f"sign {fr.get(k, {}).get('sign', '')}</td>" for k in ("CA", "FA"))
        rows2.append(f"<tr><td>{m}</td>{cells}{frc}</tr>")
    img_html = "".join(f"<figure>{_img(f)}</figure>" for f in sorted(figs.glob("*.png")))
    failed = stats.get("failed_trials", [])
    if failed:
        items = "".join(f"<tr><td>{html.escape(f['trial'])}</td><td>{html.escape(f['reason'])}"
                        f"</td></tr>" for f in failed)
        failed_html = (f"<h2>Failed trials ({len(failed)})</h2><p>Not scored: they are "
                       f"missing from every statistic above and below. Rerun them with "
                       f"<code>fourarm study --resume</code>.</p><table><tr><th>trial</th>"
                       f"<th>reason</th></tr>{items}</table>")
    else:
        failed_html = "<p>No trial failed.</p>"
    faulted = stats.get("faulted_trials", [])
    if faulted:
        items = "".join(f"<tr><td>{html.escape(f['trial'])}</td><td>{html.escape(f['reason'])}"
                        f"</td></tr>" for f in faulted)
        failed_html += (f"<h2>Trials ended by a safe stop ({len(faulted)})</h2><p>Scored as "
                        "measured up to the stop (the robots held, the platforms were freed, "
                        "the trial ended).</p><table><tr><th>trial</th><th>reason</th></tr>"
                        f"{items}</table>")
    rep = stats.get("figure_8_trials", {})
    rep_html = ("<p>Figure 8 analogs: per strategy the trial whose success is nearest the "
                "strategy's median (" + html.escape(", ".join(
                    f"{s}: {r['participant']}" for s, r in rep.items())) +
                "); falls marked in red.</p>") if rep else ""
    doc = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>fourarm study report</title>
<style>body{{font-family:sans-serif;max-width:1200px;margin:2em auto;color:#222}}
table{{border-collapse:collapse;font-size:12px;margin:1em 0}}td,th{{border:1px solid #bbb;
padding:3px 6px}}img{{max-width:100%}}figure{{margin:1em 0}}</style></head><body>
<h1>fourarm study report</h1>
<p>fourarm {html.escape(__version__)}. Participants: {who}.
Design: {len(cfg['strategies'])} strategies ({html.escape(', '.join(cfg['strategies']))}),
each participant in a balanced-Latin-square order, seed {cfg['seed']}, time limit
{cfg['max_time_s']:g} s{', with a training trial per strategy (not scored)'
if cfg.get('training') else ''}. {len(df)} scored trials{
f", {len(failed)} failed (listed below)" if failed else ""}.</p>
{failed_html}
{cond_html}
<h2>Study I: the four strategies</h2>
<p>Jarque–Bera per strategy; normal → repeated-measures ANOVA + Tukey HSD (the paper's choice;
the within-subject paired post-hoc is in stats.json and is the one we would trust); otherwise
Kruskal–Wallis + Dunn–Šidák. α = 0.05.</p>
<table><tr><th>metric</th><th>normal</th><th>test</th><th>statistic</th><th>p</th>
<th>significant pairs</th></tr>{''.join(rows1)}</table>
<h2>Study II: coordination (CA) × force (FA) assistance</h2>
<table><tr><th>metric</th><th>CA</th><th>FA</th><th>CA×FA</th><th>Friedman CA</th>
<th>Friedman FA</th></tr>{''.join(rows2)}</table>
<h2>Figures</h2>{rep_html}{img_html}
<script>window.addEventListener("load", function () {{
  var imgs = document.images, ok = 0;
  for (var i = 0; i < imgs.length; i++) {{
    if (imgs[i].complete && imgs[i].naturalWidth > 0) ok++;
  }}
  document.body.setAttribute("data-images-loaded", ok + "/" + imgs.length);
}});</script>
</body></html>
"""
    tmp = out / "report.html.tmp"
    tmp.write_text(doc, encoding="utf-8")
    tmp.replace(out / "report.html")
