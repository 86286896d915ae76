"""A study trusts nothing it did not verify, loses nothing, and stops when asked (issue 13
§1): manifests on resume, whole-folder replacement, Ctrl-C, orphans and the lock, an
unreachable Ray cluster."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fourarm.params import load_params
from fourarm.trial.folder import verify_trial


def _study_cmd(out, extra=(), seconds="4", workers=("--workers", "1")):
    return [sys.executable, "-m", "fourarm", "study", "--participants", "2", "--strategies",
            "U+F,C+F", "--max-time-s", seconds, "--out", str(out), *workers, "--quiet",
            *extra]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """One finished 4-trial study (copied by each test that damages it)."""
    out = tmp_path_factory.mktemp("study") / "full"
    subprocess.run(_study_cmd(out), check=True, timeout=600, capture_output=True)
    return out


def test_resume_reruns_every_damaged_trial_and_says_why(finished, tmp_path):
    cut = tmp_path / "cut"
    shutil.copytree(finished, cut)
    trials = cut / "trials"
    with open(trials / "P01_U+F" / "trial.parquet", "r+b") as f:
        f.truncate(1000)
    m = json.loads((trials / "P01_C+F" / "metrics.json").read_text())
    m.update(falls=999, success=7.5)
    (trials / "P01_C+F" / "metrics.json").write_text(json.dumps(m))
    (trials / "P02_U+F" / "metrics.json").write_text("{}")
    (trials / "P02_C+F" / "manifest.json").write_bytes(b"\x00garbage")
    for key in ("P01_U+F", "P01_C+F", "P02_U+F", "P02_C+F"):
        assert verify_trial(trials / key) != ""
    r = subprocess.run(_study_cmd(cut, ["--resume"]), capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "trial P01_U+F: run again (trial.parquet differs from its manifest digest)" in r.stderr
    assert "trial P01_C+F: run again (metrics.json differs" in r.stderr
    assert "trial P02_C+F: run again (manifest.json unreadable" in r.stderr
    assert "Traceback" not in r.stderr
    assert (cut / "metrics.csv").read_text() == (finished / "metrics.csv").read_text()
    assert "999" not in (cut / "metrics.csv").read_text()


def test_a_damaged_study_json_is_one_line(finished, tmp_path):
    cut = tmp_path / "cut"
    shutil.copytree(finished, cut)
    (cut / "study.json").write_text("garbage{")
    r = subprocess.run(_study_cmd(cut, ["--resume"]), capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and "study.json is damaged" in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_a_trial_folder_is_replaced_as_a_whole(tmp_path, monkeypatch):
    """Interrupted after the new trial.parquet was written: the folder still holds the old
    trial, complete and verified, and no temporary folder is left."""
    from fourarm.trial import run as trial_run

    p = load_params(strategy="U")
    out = tmp_path / "t"
    trial_run.run_trial_to_dir(p, out, seed=1, max_time_s=0.5)
    before = {f.name: f.read_bytes() for f in out.iterdir()}
    assert verify_trial(out) == ""

    def interrupted(*_a, **_k):
        raise KeyboardInterrupt

    monkeypatch.setattr(trial_run, "plot_forces", interrupted)
    with pytest.raises(KeyboardInterrupt):
        trial_run.run_trial_to_dir(p, out, seed=2, max_time_s=0.5)
    assert {f.name: f.read_bytes() for f in out.iterdir()} == before
    assert [x.name for x in tmp_path.iterdir()] == ["t"]


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def _wait_for_a_worker(proc, out) -> list[int]:
    deadline = time.time() + 120
    while time.time() < deadline:
        kids = [k for k in _children(proc.pid) if _alive(k)]
        if kids and any((out / "trials").glob(".*.tmp-*")):
            return kids
        time.sleep(0.1)
    raise AssertionError("no worker started")


@pytest.mark.skipif(shutil.which("pgrep") is None, reason="needs pgrep")
def test_ctrl_c_stops_within_2_s_and_the_study_resumes(finished, tmp_path):
    out = tmp_path / "int"
    proc = subprocess.Popen(_study_cmd(out, seconds="20"), start_new_session=True,
                            stderr=subprocess.PIPE, text=True)
    workers = _wait_for_a_worker(proc, out)
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C in a terminal: the whole process group
    _, err = proc.communicate(timeout=30)
    stopped_s = time.monotonic() - t0
    assert proc.returncode == 130 and stopped_s < 2.0, (stopped_s, err[-1000:])
    assert "--resume" in err and "Traceback" not in err
    time.sleep(0.5)
    assert not any(_alive(w) for w in workers)
    assert not list((out / "trials").glob(".*"))  # no temporary folder left
    r = subprocess.run(_study_cmd(out, ["--resume"], seconds="20"), capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert len((out / "metrics.csv").read_text().splitlines()) == 5


@pytest.mark.skipif(shutil.which("pgrep") is None, reason="needs pgrep")
def test_workers_die_with_their_parent_and_the_lock_guards_the_study(tmp_path):
    out = tmp_path / "lock"
    proc = subprocess.Popen(_study_cmd(out, seconds="20"), start_new_session=True)
    workers = _wait_for_a_worker(proc, out)
    # a second study on the same folder is refused while the first one writes it
    r = subprocess.run(_study_cmd(out, ["--resume"], seconds="20"), capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and "another fourarm study is writing it" in r.stderr
    assert f"pid {proc.pid}" in r.stderr
    os.kill(proc.pid, signal.SIGKILL)  # the parent only
    proc.wait()
    deadline = time.time() + 5
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers), "an orphan worker lives on"
    # the dead study's lock is stale: a resume takes it over and finishes the study
    r = subprocess.run(_study_cmd(out, ["--resume"], seconds="4"), capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and "was started with" in r.stderr  # other max_time_s: refused
    r = subprocess.run(_study_cmd(out, ["--resume"], seconds="20"), capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]


def test_an_unreachable_ray_cluster_fails_fast_before_writing(tmp_path):
    out = tmp_path / "ray"
    t0 = time.monotonic()
    r = subprocess.run(_study_cmd(out, ["--ray", "127.0.0.1:1"], workers=()),
                       capture_output=True, text=True, timeout=60)
    assert time.monotonic() - t0 < 15.0
    assert r.returncode == 2 and "no Ray cluster answers there" in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()
    r = subprocess.run(_study_cmd(out, ["--ray", "nowhere"], workers=()), capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "HOST:PORT" in r.stderr


def test_report_lists_trials_ended_by_a_safe_stop(finished, tmp_path):
    from fourarm.study.report import build_report

    cut = tmp_path / "cut"
    shutil.copytree(finished, cut)
    csv = (cut / "metrics.csv").read_text().splitlines()
    head = csv[0].split(",")
    k = head.index("faulted")
    row = csv[1].split(",")
    row[k] = "True"
    csv[1] = ",".join(row)
    (cut / "metrics.csv").write_text("\n".join(csv) + "\n")
    key = f"{row[head.index('participant')]}_{row[head.index('strategy')]}"
    m = json.loads((cut / "trials" / key / "metrics.json").read_text())
    m.update(faulted=True, fault_reason="palm speed over its limit", fault_t_s=3.25)
    (cut / "trials" / key / "metrics.json").write_text(json.dumps(m))
    stats = build_report(cut)
    assert stats["faulted_trials"] == [
        {"trial": key, "reason": "safe stop at 3.25 s: palm speed over its limit"}]
    assert "Trials ended by a safe stop (1)" in (cut / "report.html").read_text()


@pytest.mark.parametrize("content", [b"", b"participant,strategy\n", b"\x00\x01binary"])
def test_report_on_an_empty_or_damaged_metrics_csv_is_one_line(finished, tmp_path, content):
    cut = tmp_path / "cut"
    shutil.copytree(finished, cut)
    (cut / "metrics.csv").write_bytes(content)
    r = subprocess.run([sys.executable, "-m", "fourarm", "report", str(cut)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "metrics.csv" in r.stderr and "Traceback" not in r.stderr


def test_verified_trial_names_what_is_wrong(tmp_path):
    from fourarm.trial.folder import write_manifest

    d = tmp_path / "t"
    d.mkdir()
    (d / "metrics.json").write_text(json.dumps({"x": 1}))
    write_manifest(d, {"key": "a"}, 10)
    assert verify_trial(d, {"key": "b"}) == "manifest.json is of another trial spec"
    assert verify_trial(d, {"key": "a"}) == "metrics.json lacks subtasks_completed"
    assert verify_trial(Path(tmp_path / "none")) == "not run"
