"""Studies: statistics against references, resume after SIGKILL, Ray equals the local pool,
and the report in a real headless browser."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pingouin as pg
import pytest
from scipy import stats as ss

from fourarm.study.design import balanced_latin_square, make_design
from fourarm.study.questionnaires import ITEM_COLUMNS, read_answers, score, write_template
from fourarm.study.stats import study_one, study_two

STRATS = ["U", "U+F", "C", "C+F"]


def test_balanced_latin_square_is_balanced():
    sq = balanced_latin_square(4)
    for row in sq:
        assert sorted(row) == [0, 1, 2, 3]
    for col in range(4):
        assert sorted(r[col] for r in sq) == [0, 1, 2, 3]
    follows = {(r[k], r[k + 1]) for r in sq for k in range(3)}
    assert len(follows) == 12  # every ordered pair exactly once
    d = make_design(8, STRATS, 3)
    assert len(d) == 32 and make_design(8, STRATS, 3) == d


def _long(df_wide, subject, cols):
    return df_wide.melt(id_vars=[subject], value_vars=cols, var_name="strategy", value_name="y")


def test_rm_anova_matches_statsmodels_on_a_pingouin_dataset():
    from statsmodels.stats.anova import AnovaRM

    df = pg.read_dataset("rm_anova_wide").dropna().reset_index()
    cols = [c for c in df.columns if c not in ("index",)][:4]
    long = df.melt(id_vars=["index"], value_vars=cols, var_name="strategy", value_name="v")
    mapping = dict(zip(cols, STRATS, strict=True))
    long["strategy"] = long["strategy"].map(mapping)
    long = long.rename(columns={"index": "participant"})
    res = study_one(long.rename(columns={"v": "metric"}), "metric", STRATS)
    ref = AnovaRM(long, "v", "participant", within=["strategy"]).fit().anova_table
    # the branch the procedure must take, decided here from scipy's Jarque-Bera (alpha 0.05)
    groups = [long.loc[long.strategy == s, "v"] for s in STRATS]
    normal = all(ss.jarque_bera(g).pvalue >= 0.05 for g in groups)
    assert res["normal"] is normal
    if normal:
        assert res["test"] == "repeated-measures ANOVA"
        assert res["statistic"] == pytest.approx(float(ref["F Value"].iloc[0]), rel=1e-9)
        assert res["p"] == pytest.approx(float(ref["Pr > F"].iloc[0]), rel=1e-9)
    else:
        assert res["test"] == "Kruskal-Wallis"
        assert res["statistic"] == pytest.approx(ss.kruskal(*groups).statistic)


def _synthetic(seed=0, n=12, normal=True):
    rng = np.random.default_rng(seed)
    rows = []
    effect = {"U": 0.0, "U+F": 1.0, "C": 0.3, "C+F": 1.8}
    for p in range(n):
        base = rng.normal(0, 0.5)
        for s in STRATS:
            e = rng.normal(0, 0.4) if normal else rng.exponential(0.4)
            rows.append({"participant": f"P{p}", "strategy": s, "m": base + effect[s] + e})
    return pd.DataFrame(rows)


def test_study_one_against_direct_scipy():
    df = _synthetic()
    res = study_one(df, "m", STRATS)
    for s in STRATS:
        jb = ss.jarque_bera(df.loc[df.strategy == s, "m"])
        assert res["normality"]["per_strategy"][s]["p"] == pytest.approx(jb.pvalue)
    assert res["test"] == "repeated-measures ANOVA" and res["significant"]
    w = df.pivot(index="participant", columns="strategy", values="m")[STRATS].to_numpy()
    n, k = w.shape
    gm = w.mean()
    ss_cond = n * ((w.mean(axis=0) - gm) ** 2).sum()
    ss_subj = k * ((w.mean(axis=1) - gm) ** 2).sum()
    ss_err = ((w - gm) ** 2).sum() - ss_cond - ss_subj
    F = (ss_cond / (k - 1)) / (ss_err / ((n - 1) * (k - 1)))
    assert res["statistic"] == pytest.approx(F)
    assert res["p"] == pytest.approx(ss.f.sf(F, k - 1, (n - 1) * (k - 1)))
    # non-normal data take the non-parametric branch
    df2 = df.copy()
    df2.loc[df2.strategy == "U", "m"] = [0] * 11 + [40]
    r2 = study_one(df2, "m", STRATS)
    assert r2["test"] == "Kruskal-Wallis"
    groups = [df2.loc[df2.strategy == s, "m"] for s in STRATS]
    assert r2["statistic"] == pytest.approx(ss.kruskal(*groups).statistic)


def test_study_two_coefficients_and_friedman():
    df = _synthetic(1)
    r = study_two(df, "m")
    c = r["coefficients"]
    assert sum(c["gamma_CA"].values()) == pytest.approx(0, abs=1e-12)  # eq. 30
    assert sum(c["gamma_FA"].values()) == pytest.approx(0, abs=1e-12)
    assert sum(c["gamma_CAxFA"].values()) == pytest.approx(0, abs=1e-12)
    cell = df.loc[df.strategy == "C+F", "m"].mean()
    assert c["kappa"] + c["gamma_CA"]["C"] + c["gamma_FA"]["w.F"] + c["gamma_CAxFA"]["C*w.F"] \
        == pytest.approx(cell)  # eq. 29 reproduces the cell mean
    assert r["friedman"]["FA"]["sign"] == 1
    from statsmodels.stats.anova import AnovaRM

    d = df.assign(CA=df.strategy.isin(["C", "C+F"]), FA=df.strategy.isin(["U+F", "C+F"]))
    ref = AnovaRM(d, "m", "participant", within=["CA", "FA"]).fit().anova_table
    assert r["anova"]["effects"]["CA*FA"]["F"] == pytest.approx(
        float(ref.loc["CA:FA", "F Value"]), rel=1e-9)


def test_questionnaires_template_scores_and_cronbach(tmp_path):
    f = tmp_path / "q.csv"
    write_template(f, ["P01", "P02", "P03"], STRATS)
    df = pd.read_csv(f)
    rng = np.random.default_rng(2)
    for c in ITEM_COLUMNS:
        df[c] = rng.integers(1, 6, len(df))
    df["ease_2"] = 6 - df["ease_1"]  # reverse item agreeing with item 1 after reversal
    df.to_csv(f, index=False)
    scores, alphas = score(read_answers(f))
    row = df.iloc[0]
    items = [row[f"ease_{k}"] for k in range(1, 18)]
    items[1] = 6 - items[1]
    assert scores.iloc[0]["ease_of_use"] == pytest.approx(np.mean(items))
    ref = pg.cronbach_alpha(data=df[["fluency_1", "fluency_2"]].astype(float))[0]
    assert alphas["fluency"]["alpha"] == pytest.approx(ref)
    df.loc[0, "trust_1"] = 7
    df.to_csv(f, index=False)
    from fourarm.errors import ConfigError

    with pytest.raises(ConfigError, match="trust_1 on line 2"):
        read_answers(f)


def _study_cmd(out, extra=()):
    return [sys.executable, "-m", "fourarm", "study", "--participants", "2", "--strategies",
            "U+F,C+F", "--max-time-s", "4", "--out", str(out), "--workers", "1", "--quiet",
            *extra]


def test_resume_after_sigkill_gives_identical_metrics(tmp_path):
    full, cut = tmp_path / "full", tmp_path / "cut"
    subprocess.run(_study_cmd(full), check=True, timeout=600)
    proc = subprocess.Popen(_study_cmd(cut), start_new_session=True)
    deadline = time.time() + 300
    while time.time() < deadline:
        done = [d for d in (cut / "trials").glob("*") if (d / "metrics.json").exists()]
        if len(done) >= 1:
            break
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (cut / "metrics.csv").exists() or len(done) < 4
    subprocess.run(_study_cmd(cut, ["--resume"]), check=True, timeout=600)
    assert (full / "metrics.csv").read_text() == (cut / "metrics.csv").read_text()
    assert not list((cut / "trials").glob("*.tmp-*"))
    # running again without --resume refuses and loses nothing
    r = subprocess.run(_study_cmd(cut), capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--resume" in r.stderr


@pytest.mark.slow
def test_ray_backend_equals_local_pool(tmp_path):
    from fourarm.study.runner import run_study

    a = run_study(tmp_path / "local", 2, ["U+F", "C+F"], seed=1, workers=2, max_time_s=3,
                  progress=False, analyse=False)
    b = run_study(tmp_path / "ray", 2, ["U+F", "C+F"], seed=1, workers=2, ray_address="local",
                  max_time_s=3, progress=False, analyse=False)
    assert a["rows"] == b["rows"] == 4
    assert (tmp_path / "local" / "metrics.csv").read_text() == \
        (tmp_path / "ray" / "metrics.csv").read_text()
    for d in ("local", "ray"):  # how the run went: both back-ends report their workers' memory
        run = json.loads((tmp_path / d / "run_summary.json").read_text())
        assert run["rows"] == 4 and run["failed"] == 0
        assert 50.0 < run["worker_peak_rss_mb"] < 4000.0


@pytest.mark.skipif(shutil.which("chromium") is None, reason="Debian's chromium not installed")
def test_report_in_a_headless_browser(tmp_path):
    out = tmp_path / "s"
    subprocess.run(_study_cmd(out), check=True, timeout=600)
    html = (out / "report.html").read_text()
    assert "virtual participants" in html and "fourarm-vp" in html
    # nothing but embedded data: no http(s) URL in any src or href
    import re

    assert not re.search(r'(src|href)\s*=\s*"(?!data:)', html)
    dom = subprocess.run(
        ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=5000",
         "--proxy-server=127.0.0.1:9", "--dump-dom", (out / "report.html").as_uri()],
        capture_output=True, text=True, timeout=120).stdout
    m = re.search(r'data-images-loaded="(\d+)/(\d+)"', dom)
    n_png = len(list((out / "figures").glob("*.png")))
    assert m and m.group(1) == m.group(2) and int(m.group(2)) == n_png >= 2
    assert Path(out / "stats.json").exists()


def test_a_crashing_trial_is_recorded_and_does_not_stop_the_study(tmp_path):
    import json
    from dataclasses import asdict

    from fourarm.study.design import TrialSpec
    from fourarm.study.runner import run_one, trial_complete

    bad = TrialSpec("P01", 0, "X", 1, 0)  # an impossible strategy: the trial raises
    (tmp_path / "trials").mkdir()
    r = run_one(asdict(bad), str(tmp_path), 1.0, {"n": 1, "seed": 0})
    assert r["status"] == "failed"
    failed = json.loads((tmp_path / "trials" / bad.key / "failed.json").read_text())
    assert "strategy" in failed["error"] and "Traceback" in failed["traceback"]
    assert not trial_complete(tmp_path / "trials" / bad.key)
    good = TrialSpec("P01", 0, "U+F", 1, 0)
    assert run_one(asdict(good), str(tmp_path), 1.0, {"n": 1, "seed": 0})["status"] == "ok"
    assert trial_complete(tmp_path / "trials" / good.key)


def test_representative_trial_is_the_one_nearest_the_median_success():
    import pandas as pd

    from fourarm.study.report import representative_trials

    df = pd.DataFrame({"participant": ["P01", "P02", "P03", "P04", "P01", "P02"],
                       "strategy": ["U"] * 4 + ["C"] * 2,
                       "success": [0.1, 0.5, 0.7, 0.9, 0.2, 0.4]})
    chosen = representative_trials(df, ["U", "C"])
    assert chosen["U"] == ("P02", 0.5, 0.6)  # median 0.6: 0.5 and 0.7 tie, the first wins
    assert chosen["C"] == ("P01", 0.2, pytest.approx(0.3))


def test_report_lists_failed_trials_and_draws_one_figure_8_per_strategy(tmp_path):
    from fourarm.study.report import build_report
    from fourarm.study.runner import run_study

    out = tmp_path / "s"
    run_study(out, 2, ["U", "C+F"], seed=1, workers=1, max_time_s=2, progress=False)
    html = (out / "report.html").read_text()
    assert "No trial failed" in html
    (out / "trials" / "P02_U" / "failed.json").write_text(
        '{"key": "P02_U", "error": "SimulationError: the physics diverged"}')
    stats = build_report(out)
    html = (out / "report.html").read_text()
    assert "Failed trials (1)" in html and "the physics diverged" in html
    assert stats["failed_trials"] == [{"trial": "P02_U",
                                       "reason": "SimulationError: the physics diverged"}]
    figs = sorted(p.name for p in (out / "figures").glob("fig08_*.png"))
    assert figs == ["fig08_1_U.png", "fig08_2_CpF.png"]
    assert set(stats["figure_8_trials"]) == {"U", "C+F"}
