"""The bridge's commands: ``fourarm control`` (the controller writing a trial folder),
``fourarm serve`` (the stand-in) and ``fourarm run --bridge`` (both as separate processes on
loopback, the trial collected in one folder).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from fourarm.errors import ConfigError
from fourarm.params import Params, params_from_dict

RATES_HZ = (200, 1000)


def at_rate(p: Params, rate_hz: int | None) -> Params:
    """``p`` with the control period of ``rate_hz`` (200: Appendix B; 1000: the rate of KUKA
    FRI and libfranka). The physics step divides it; the other parameters stay as they are
    (their times are in seconds), and the stability check of the sampled loops runs again."""
    if rate_hz is None or round(1.0 / p.timing.control_dt_s) == rate_hz:
        return p
    if rate_hz not in RATES_HZ:
        raise ConfigError(f"--rate-hz {rate_hz}: expected one of {RATES_HZ}")
    return params_from_dict({"timing": {"control_dt_s": 1.0 / rate_hz}}, base=p)


def control_to_dir(p: Params, out: Path, *, variant: str | None = None, seed: int = 0,
                   participant: str = "devices", mcap: bool = False, progress: bool = False,
                   **kw) -> tuple[int, dict, str]:
    """Run the controller (keywords of :class:`fourarm.bridge.controller.Controller`) and
    write its trial into ``out`` as ``fourarm run`` does (Parquet, metrics, figure, manifest;
    MCAP with ``mcap``; a progress bar with ``progress``). Returns (exit status, metrics,
    message)."""
    from fourarm.bridge.controller import Controller
    from fourarm.progress import progress_bar
    from fourarm.trial.folder import check_out_dir, replace_dir
    from fourarm.trial.run import trial_result, write_trial_files

    out = Path(out)
    tmp = check_out_dir(out)
    try:
        c = Controller(p, variant, **kw)
        t0 = time.perf_counter()
        try:
            rc = c.run(progress_bar(f"{c.strategy.name:>3} {c.mode}") if progress else None)
        finally:
            c.link.close()
        result = trial_result(c, None, p, seed, time.perf_counter() - t0, name=participant)
        result.metrics["bridge"] = c.report()
        if rc:
            result.metrics["ended"] = c.message
        if mcap:
            from fourarm.bridge.mcap_log import write_mcap

            write_mcap(result.log, tmp / "trial.mcap")
        write_trial_files(result, tmp)
        replace_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return rc, result.metrics, c.message


def merge_devices_report(out: Path, report: dict, replay: Path | None = None) -> dict:
    """The stand-in's report into the trial's metrics (its workload proxies where the
    in-process trial has them, the rest under ``bridge.devices``) and its exact replay
    (``replay``, moved to ``replay.npz``) into the folder; the manifest again."""
    from fourarm.sim.replay import REPLAY_FILE
    from fourarm.trial.files import atomic_write
    from fourarm.trial.folder import write_manifest

    path = Path(out) / "metrics.json"
    metrics = json.loads(path.read_text())
    report = dict(report)
    if "workload_proxies" in report:
        metrics["workload_proxies"] = report.pop("workload_proxies")
    metrics["participant"] = report.pop("participant", metrics["participant"])
    metrics.setdefault("bridge", {})["devices"] = report
    atomic_write(path, lambda t: t.write_text(json.dumps(metrics, indent=2) + "\n"))
    if replay is not None and Path(replay).is_file():
        os.replace(replay, Path(out) / REPLAY_FILE)
    manifest = json.loads((Path(out) / "manifest.json").read_text())
    write_manifest(out, manifest.get("spec"), manifest.get("rows"))
    return metrics


def _common_args(a) -> list[str]:
    args = ["--strategy", a.strategy, "--seed", str(a.seed), "--max-time-s",
            repr(a.max_time_s), "--bridge", a.bridge, "--domain-id", str(a.domain_id),
            "--interface", a.interface, "--watchdog-periods", str(a.watchdog_periods),
            "--give-up-s", repr(a.give_up_s)]
    if a.config:
        args += ["--config", a.config]
    if a.rate_hz:
        args += ["--rate-hz", str(a.rate_hz)]
    return args


def run_bridged(a, out: Path) -> tuple[int, dict, str]:
    """``fourarm run --bridge``: the stand-in and the controller as two processes (this
    Python, ``-m fourarm``) on loopback and the domain ``a.domain_id``; the stand-in's report
    merged into the trial's metrics. Returns (the controller's exit status, metrics,
    message)."""
    from fourarm.jit import ensure_fresh_caches

    ensure_fresh_caches()  # once, here, not racing in the two children
    out = Path(out)
    report = out.with_name(out.name + ".devices.json")
    replay = out.with_name(out.name + ".devices.npz")
    report.unlink(missing_ok=True)
    replay.unlink(missing_ok=True)
    py = [sys.executable, "-m", "fourarm"]
    env = dict(os.environ)
    serve = subprocess.Popen([*py, "serve", *_common_args(a), "--participant", a.participant,
                              "--report", str(report), "--replay", str(replay)], env=env)
    control = subprocess.Popen([*py, "control", *_common_args(a), "--out", str(out),
                                "--participant-name", a.participant,
                                *(["--mcap"] if a.mcap else []), "--quiet"], env=env)
    try:
        serve_gone_at = None
        while control.poll() is None:
            time.sleep(0.05)
            if serve_gone_at is None and serve.poll() is not None and serve.returncode != 0:
                serve_gone_at = time.monotonic()  # the controller notices within give_up_s
            if serve_gone_at is not None and time.monotonic() - serve_gone_at > \
                    a.give_up_s + 5.0:  # it never matched: it would wait for its start
                control.kill()
                control.wait()
                return 1, {}, f"the stand-in failed (exit {serve.returncode}; its error above)"
        try:
            serve_rc = serve.wait(timeout=a.give_up_s + 10)
        except subprocess.TimeoutExpired:
            serve.kill()
            serve_rc = serve.wait()
    except BaseException:
        for proc in (serve, control):
            proc.kill()
            proc.wait()
        raise
    if control.returncode not in (0, 3, 4) or not (out / "metrics.json").exists():
        return control.returncode or 1, {}, f"the controller failed (exit {control.returncode})"
    metrics = json.loads((out / "metrics.json").read_text())
    if report.exists():
        metrics = merge_devices_report(out, json.loads(report.read_text()), replay)
        report.unlink()
    replay.unlink(missing_ok=True)
    message = metrics.get("ended", "")
    if serve_rc not in (0, 4, -9):
        message = (message + "; " if message else "") + f"the stand-in exited {serve_rc}"
    return control.returncode, metrics, message
