"""The paper's statistics (§3.3.3) with library functions (reference-data §6).

Study I, per metric (participants x strategies, complete cases): Jarque-Bera on each strategy's
values; if none rejects normality at alpha, a one-way repeated-measures ANOVA (pingouin
``rm_anova``, with the Greenhouse-Geisser p) and the paper's Tukey HSD post-hoc (pingouin
``pairwise_tukey``; it assumes independent groups), plus a within-subject post-hoc (paired t
tests, Holm; ``pairwise_tests``) — the one we would trust after a repeated-measures design;
otherwise Kruskal-Wallis (scipy) and Dunn with Sidak correction (scikit-posthocs).

Study II (all four strategies): coordination assistance CA (C, C+F) x force assistance FA
(U+F, C+F). A two-way repeated-measures ANOVA with interaction (pingouin ``rm_anova``), the
constant-coefficient model of eqs. 29-30 (effects coding: kappa the grand mean, each gamma the
deviation of a level's or cell's mean, summing to zero), and a Friedman test per factor
(pingouin ``friedman``) on each participant's mean over the other factor's levels, with the
sign of the effect (+ when the level *with* the assistance has the higher mean).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd

ALPHA = 0.05
STUDY_METRICS = (
    [f"efficiency_{k}" for k in range(1, 9)]
    + ["subtasks_completed", "falls", "success", "total_time_s", "force_mean_left_n",
       "force_mean_right_n", "force_std_left_n", "force_std_right_n",
       "foot_effort_integral_s", "peak_fatigue", "mode_switches_seen"]
)


def _f(x) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _complete(df: pd.DataFrame, metric: str, strategies: list[str]) -> pd.DataFrame:
    d = df[["participant", "strategy", metric]].dropna()
    d = d[d["strategy"].isin(strategies)]
    counts = d.groupby("participant")["strategy"].nunique()
    keep = counts[counts == len(strategies)].index
    return d[d["participant"].isin(keep)].rename(columns={metric: "y"})


def study_one(df: pd.DataFrame, metric: str, strategies: list[str]) -> dict:
    """Study I for one metric."""
    import pingouin as pg
    import scikit_posthocs as sp
    from scipy import stats

    d = _complete(df, metric, strategies)
    out: dict = {"metric": metric, "n_participants": int(d["participant"].nunique()),
                 "means": {s: _f(d.loc[d.strategy == s, "y"].mean()) for s in strategies}}
    if out["n_participants"] < 3 or d["y"].nunique() < 2:
        out["test"] = "none"
        out["note"] = "too few participants or a constant metric"
        return out
    groups = [d.loc[d.strategy == s, "y"].to_numpy(float) for s in strategies]
    jb = {}
    for s, g in zip(strategies, groups, strict=True):
        r = stats.jarque_bera(g)
        jb[s] = {"statistic": _f(r.statistic), "p": _f(r.pvalue)}
    out["normality"] = {"test": "Jarque-Bera", "per_strategy": jb}
    normal = all((v["p"] is None) or v["p"] >= ALPHA for v in jb.values())
    out["normal"] = bool(normal)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if normal:
            aov = pg.rm_anova(data=d, dv="y", within="strategy", subject="participant",
                              correction=True, detailed=False)
            row = aov.iloc[0]
            out["test"] = "repeated-measures ANOVA"
            out["statistic"] = _f(row["F"])
            out["df"] = [_f(row["ddof1"]), _f(row["ddof2"])]
            out["p"] = _f(row["p_unc"])
            out["p_gg"] = _f(row.get("p_GG_corr", np.nan))
            tk = pg.pairwise_tukey(data=d, dv="y", between="strategy")
            out["posthoc"] = {"test": "Tukey HSD (as in the paper; assumes independent groups)",
                              "pairs": [{"a": r.A, "b": r.B, "p": _f(r["p_tukey"])}
                                        for _, r in tk.iterrows()]}
            pw = pg.pairwise_tests(data=d, dv="y", within="strategy", subject="participant",
                                   padjust="holm")
            out["posthoc_within"] = {
                "test": "paired t tests, Holm (the one we would trust for a within design)",
                "pairs": [{"a": r.A, "b": r.B, "p": _f(r.get("p_corr", r["p_unc"]))}
                          for _, r in pw.iterrows()]}
        else:
            r = stats.kruskal(*groups)
            out["test"] = "Kruskal-Wallis"
            out["statistic"] = _f(r.statistic)
            out["p"] = _f(r.pvalue)
            dn = sp.posthoc_dunn(d, val_col="y", group_col="strategy", p_adjust="sidak")
            pairs = []
            for i, a in enumerate(strategies):
                for b in strategies[i + 1:]:
                    pairs.append({"a": a, "b": b, "p": _f(dn.loc[a, b])})
            out["posthoc"] = {"test": "Dunn-Sidak", "pairs": pairs}
    out["significant"] = out.get("p") is not None and out["p"] < ALPHA
    return out


def study_two(df: pd.DataFrame, metric: str) -> dict:
    """Study II for one metric: 2 x 2 within design, eqs. 29-30, Friedman per factor."""
    import pingouin as pg

    strategies = ["U", "U+F", "C", "C+F"]
    d = _complete(df, metric, strategies)
    out: dict = {"metric": metric, "n_participants": int(d["participant"].nunique())}
    if out["n_participants"] < 3 or d["y"].nunique() < 2:
        out["note"] = "too few participants or a constant metric"
        return out
    d = d.assign(CA=d.strategy.isin(["C", "C+F"]).map({True: "C", False: "U"}),
                 FA=d.strategy.isin(["U+F", "C+F"]).map({True: "w.F", False: "w.o.F"}))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        aov = pg.rm_anova(data=d, dv="y", within=["CA", "FA"], subject="participant")
    effects = {}
    for _, r in aov.iterrows():
        name = str(r["Source"]).replace(" ", "")
        effects[name] = {"F": _f(r["F"]), "df": [_f(r["ddof1"]), _f(r["ddof2"])],
                         "p": _f(r["p_unc"])}
    out["anova"] = {"test": "two-way repeated-measures ANOVA", "effects": effects}
    kappa = float(d["y"].mean())
    g_ca = {lvl: float(d.loc[d.CA == lvl, "y"].mean()) - kappa for lvl in ("U", "C")}
    g_fa = {lvl: float(d.loc[d.FA == lvl, "y"].mean()) - kappa for lvl in ("w.o.F", "w.F")}
    g_int = {}
    for a in ("U", "C"):
        for b in ("w.o.F", "w.F"):
            cell = float(d.loc[(d.CA == a) & (d.FA == b), "y"].mean())
            g_int[f"{a}*{b}"] = cell - kappa - g_ca[a] - g_fa[b]
    out["coefficients"] = {"kappa": kappa, "gamma_CA": g_ca, "gamma_FA": g_fa,
                           "gamma_CAxFA": g_int}
    fr = {}
    for factor, with_level in (("CA", "C"), ("FA", "w.F")):
        # each participant's mean over the other factor's levels (blocks = participants)
        m = d.groupby(["participant", factor], as_index=False)["y"].mean()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = pg.friedman(data=m, dv="y", within=factor, subject="participant")
        r = res.iloc[0]
        diff = float(m.loc[m[factor] == with_level, "y"].mean()
                     - m.loc[m[factor] != with_level, "y"].mean())
        fr[factor] = {"Q": _f(r["Q"]), "p": _f(r["p_unc"]),
                      "sign": int(np.sign(diff)), "difference": diff}
    out["friedman"] = fr
    return out


def analyse(df: pd.DataFrame, strategies: list[str]) -> dict:
    """Everything that goes into stats.json."""
    res = {"alpha": ALPHA, "strategies": strategies, "study_I": {}, "study_II": {}}
    for metric in STUDY_METRICS:
        if metric in df.columns:
            res["study_I"][metric] = study_one(df, metric, strategies)
            if set(strategies) == {"U", "U+F", "C", "C+F"}:
                res["study_II"][metric] = study_two(df, metric)
    return res
