"""``fourarm bench``: the speed that matters, as ratios within one run.

- tick: one strategy step (``SharedControl.step``) for both arms and both platforms, per
  strategy, over observations recorded from a closed-loop trial (in-process, after warm-up);
- participant: one step of the virtual participant per control tick (planning layer once per
  period plus the compiled legs), over recorded percepts; the compiled closed-loop tick
  without physics;
- trial: a whole trial with everything on (strategy, participant, monitor, logging, files)
  against its physics floor, the same ``mj_step`` calls replaying the trial's recorded inputs;
- study: ``fourarm study`` as a user runs it, on all cores (trials per hour, peak RSS of a
  worker).
Definitions in ``docs/performance.md``. Nothing here asserts a time; the test suite only
checks that ``--quick`` works.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fourarm.jit import jit, specialized
from fourarm.operator import planner
from fourarm.operator.participant import participant_tick
from fourarm.params import STRATEGIES, load_params
from fourarm.sim import native
from fourarm.sim.devices import TwinArrays
from fourarm.sim.replay import step_inputs


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _with_tanks(p):
    """``p`` with the passivity layer on (issue 16's speed target)."""
    import dataclasses

    return dataclasses.replace(p, passivity=dataclasses.replace(p.passivity,
                                                                energy_tanks=True))


def _record(strategy: str, seconds: float, tanks: bool = False):
    """Observations and percept buffers of a short closed-loop trial with the default
    participant (driven through its ``act``, which records what the strategy and the
    participant saw at each tick)."""
    from fourarm.operator.participant import VirtualParticipant
    from fourarm.operator.population import ParticipantParams
    from fourarm.percept import percept_buffer
    from fourarm.sim.loop import ClosedLoop
    from fourarm.strategies import Observation

    p = load_params(strategy=strategy)
    if tanks:
        p = _with_tanks(p)
    vp = VirtualParticipant(ParticipantParams(), p, 0)
    loop = ClosedLoop(p, vp, max_time_s=seconds)
    obs, percepts = [], []
    act = vp.act

    def rec_act(pc, rng=None):
        x = loop.state.x[0]  # what this tick's strategy step read
        obs.append(Observation.from_sensed(x))
        percepts.append(percept_buffer(pc))
        return act(pc, rng)

    vp.act = rec_act
    loop.run()
    return p, obs, np.array(percepts)


def bench_ticks(seconds: float, repeats: int, tanks: bool = False) -> dict:
    """``SharedControl.step`` per strategy over observations recorded in a closed-loop trial.
    ``repeats`` rounds, each timing one pass per strategy in turn (interleaved, so that a slow
    spell of the machine hits one round, not one strategy); per strategy the round with the
    lowest median is reported (its median and 99th percentile: the minimum is the usual
    estimate of a cost under interference, as for the trial), ``rounds_median_us`` lists
    every round's median."""
    from fourarm.strategies import SharedControl

    runs = {}
    for s in STRATEGIES:
        p, obs, _ = _record(s, seconds, tanks)
        sc = SharedControl(p)
        st = sc.initial_state()
        for o in obs[:200]:  # warm-up
            st, _, _ = sc.step(st, o, 0.005)
        runs[s] = (sc, obs, [])
    for _ in range(repeats):
        for sc, obs, rounds in runs.values():
            st = sc.initial_state()
            samples = np.empty(len(obs))
            for k, o in enumerate(obs):
                t0 = time.perf_counter_ns()
                st, _, _ = sc.step(st, o, 0.005)
                samples[k] = time.perf_counter_ns() - t0
            rounds.append(samples / 1e3)
    out = {}
    for s, (_, _, rounds) in runs.items():
        best = min(rounds, key=np.median)
        out[s] = {"median_us": float(np.median(best)), "p99_us": float(np.percentile(best, 99)),
                  "rounds_median_us": [float(np.median(r)) for r in rounds]}
    return out


@jit
def _replay_participant(vp, bufs, rng, leg_rng, with_legs: bool) -> int:
    """The participant alone over recorded percept buffers: ``participant_tick`` each tick
    (``with_legs``), else only its planning layer once per period."""
    foot = np.empty((2, 5))
    for k in range(bufs.shape[0]):
        if with_legs:
            participant_tick(vp, bufs[k], rng, leg_rng, foot)
        elif k % vp.plan_every == 0:
            planner.plan(vp.plan, bufs[k], rng, leg_rng)
    return bufs.shape[0]


def bench_participant(seconds: float) -> dict:
    """One step of the virtual participant per control tick over recorded percepts, as
    trials run it (``participant_tick``: the planning layer once per planning period, the
    legs every tick), in blocks of 25 planning periods, each one compiled call (its call
    overhead included); ``participant_us_median`` is the median over blocks of the per-tick
    cost, ``participant_plan_us_median`` the planning layer alone per update,
    ``participant_legs_us_median`` the difference per tick."""
    from fourarm.operator.participant import VirtualParticipant
    from fourarm.operator.population import ParticipantParams

    p, _, bufs = _record("C+F", seconds)

    def blocks(with_legs: bool) -> tuple[list[float], int]:
        vp = VirtualParticipant(ParticipantParams(), p, 0)
        every = vp.plan_every
        block = max(every, min(25, len(bufs) // (2 * every)) * every)
        times = []
        for k0 in range(0, len(bufs) - block + 1, block):
            t0 = time.perf_counter_ns()
            _replay_participant(vp.model, bufs[k0:k0 + block], vp.rng, vp.leg_rng, with_legs)
            times.append((time.perf_counter_ns() - t0) / block / 1e3)
        return times, every

    blocks(True)  # load the compiled code
    blocks(False)
    with_legs, every = blocks(True)
    plan_only, _ = blocks(False)
    skip = min(2, len(with_legs) // 2)
    tick_us = float(np.median(with_legs[skip:]))
    plan_tick_us = float(np.median(plan_only[skip:]))
    return {"participant_us_median": tick_us, "participant_plan_us_median": plan_tick_us * every,
            "participant_legs_us_median": tick_us - plan_tick_us,
            "participant_plan_every_ticks": every}


def bench_compiled_tick(seconds: float) -> float:
    """The compiled closed-loop tick without the physics (ports, strategy, participant, log
    row), per tick, in chunks of one planning period (µs)."""
    from fourarm.operator.participant import VirtualParticipant
    from fourarm.operator.population import ParticipantParams
    from fourarm.sim.loop import ClosedLoop
    from fourarm.trial.drive import run_participant

    p = load_params(strategy="C+F")
    vp = VirtualParticipant(ParticipantParams(), p, 0)
    loop = ClosedLoop(p, vp, max_time_s=seconds)
    every = vp.plan_every
    loop.twin.device.substeps = 0  # physics off: the same tick again and again
    ls = loop.state
    run = specialized(run_participant, ls, vp.model, every, loop.twin.rng, vp.rng, vp.leg_rng)
    run(ls, vp.model, loop.n_ticks // 2, loop.twin.rng, vp.rng, vp.leg_rng)
    samples = []
    for _ in range(2000):
        ls.log_n[0] = 0
        t0 = time.perf_counter_ns()
        run(ls, vp.model, every, loop.twin.rng, vp.rng, vp.leg_rng)
        samples.append((time.perf_counter_ns() - t0) / every)
    return float(np.median(np.array(samples[100:])) / 1e3)


def _twin_on(tw, data, holder) -> TwinArrays:
    """The twin's arrays over another ``MjData`` of the same model."""
    holder.setdefault("pairs", []).append(native.register(tw.model, data))
    dev = tw.arrays.dev.copy()
    dev[0].data_ptr = data._address
    dev[0].scale_display_kg = dev[0].clock_s = 0.0
    return tw.arrays._replace(
        qpos=data.qpos, qvel=data.qvel, ctrl=data.ctrl, sensordata=data.sensordata,
        xfrc_applied=data.xfrc_applied, dev=dev)


def _trial_against_physics(p, d: Path, k: int, max_time_s: float) -> dict:
    import copy

    from fourarm.trial.run import run_trial_to_dir

    cap: dict = {}

    def record(loop):
        cap["data0"] = copy.copy(loop.twin.data)
        cap["inputs"] = loop.record_inputs()  # the trial records them already (replay)
        cap["loop"] = loop

    t0 = time.perf_counter()
    r = run_trial_to_dir(p, d / f"t{k}", seed=0, max_time_s=max_time_s, on_loop=record)
    trial_wall = time.perf_counter() - t0
    loop = cap["loop"]
    n_ticks = loop.log.n
    tw, d0 = loop.twin, cap["data0"]
    warm = copy.copy(d0)
    step_inputs(_twin_on(tw, warm, cap), cap["inputs"], 0, 1)  # load the compiled code
    arrays = _twin_on(tw, d0, cap)
    t0 = time.perf_counter()
    step_inputs(arrays, cap["inputs"], 0, n_ticks)
    physics = time.perf_counter() - t0
    sim_s = n_ticks * p.timing.control_dt_s
    return {"trial_sim_s": sim_s, "trial_wall_s": trial_wall, "physics_wall_s": physics,
            "trial_over_physics_ratio": trial_wall / physics,
            "realtime_factor_1core": sim_s / trial_wall,
            "trial_loop_wall_s": r.wall_s, "loop_over_physics_ratio": r.wall_s / physics,
            "mj_step_us": physics / (n_ticks * tw.substeps) * 1e6,
            "physics_replay_max_abs_diff": float(np.max(np.abs(d0.qpos - tw.data.qpos)))}


def bench_trial(max_time_s: float, repeats: int = 3, tanks: bool = False) -> dict:
    """A whole trial to files (U+F, default participant; after a warm-up trial in the same
    process) against its physics floor: the same ``mj_step`` calls on the same model from
    the same initial state with the trial's recorded controls and hand wrench replayed,
    nothing else (the same contacts, hence the same cost per step; sensors evaluated on the
    same steps as in the trial: the last physics step of each control period). The replay
    reproduces the trial's final state (``physics_replay_max_abs_diff``, 0 when exact).
    Trial and replay are measured ``repeats`` times back to back (5 in the full run); walls
    and ratios use the fastest of each (the minimum: the usual estimate of a cost under
    interference from other load, as ``timeit`` does), ``*_runs`` list every pair's ratio."""
    p = load_params(strategy="U+F")
    if tanks:
        p = _with_tanks(p)
    with tempfile.TemporaryDirectory() as d:
        from fourarm.trial.run import run_trial_to_dir

        # warm-up as a study worker is after its first trial: imports, the IK solve of the
        # rest pose, compiled code loaded
        run_trial_to_dir(p, Path(d) / "warm", seed=0, max_time_s=0.5)
        runs = [_trial_against_physics(p, Path(d), k, max_time_s) for k in range(repeats)]
    trial = min(r["trial_wall_s"] for r in runs)
    loop = min(r["trial_loop_wall_s"] for r in runs)
    physics = min(r["physics_wall_s"] for r in runs)
    sim_s = runs[0]["trial_sim_s"]
    return {"trial_sim_s": sim_s, "trial_wall_s": trial, "trial_loop_wall_s": loop,
            "physics_wall_s": physics, "trial_over_physics_ratio": trial / physics,
            "loop_over_physics_ratio": loop / physics, "realtime_factor_1core": sim_s / trial,
            "mj_step_us": min(r["mj_step_us"] for r in runs),
            "physics_replay_max_abs_diff": max(r["physics_replay_max_abs_diff"] for r in runs),
            "trial_over_physics_ratio_runs": [r["trial_over_physics_ratio"] for r in runs],
            "loop_over_physics_ratio_runs": [r["loop_over_physics_ratio"] for r in runs],
            "trial_repeats": len(runs)}


def bench_study(n_participants: int, strategies: list[str], max_time_s: float) -> dict:
    """A short study as a user runs it: ``fourarm study`` in a fresh process on all cores
    (workers start cold: imports, compiled code loaded, IK). Trials per hour count the
    trials phase (worker start-up included); the command's own start and the study's
    analysis and report are ``study_outside_trials_wall_s``;
    ``peak_rss_mb`` is the largest peak resident memory of a trial worker."""
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "s"
        cmd = [sys.executable, "-m", "fourarm", "study", "--participants", str(n_participants),
               "--strategies", ",".join(strategies), "--max-time-s", str(max_time_s),
               "--out", str(out), "--quiet"]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if not (out / "run_summary.json").exists():
            raise RuntimeError(f"bench: the study failed: {proc.stderr.strip()[-500:]}")
        s = json.loads((out / "run_summary.json").read_text())
        sim_s = sum(float(json.loads(m.read_text()).get("sim_time_s", 0.0))
                    for m in (out / "trials").glob("*/metrics.json"))
    return {"study_trials": s["rows"], "study_trials_wall_s": s["wall_s"],
            "study_wall_s": wall, "study_outside_trials_wall_s": wall - s["wall_s"],
            "study_trials_per_hour": s["rows"] / s["wall_s"] * 3600.0,
            "study_sim_s": sim_s, "peak_rss_mb": s["worker_peak_rss_mb"],
            "study_max_time_s": max_time_s}


def _stage(text: str, progress: bool) -> None:
    if progress:
        sys.stderr.write(f"bench: {text}\n")
        sys.stderr.flush()


def run_bench(quick: bool = False, progress: bool = True) -> dict:
    import mujoco

    from fourarm import __version__

    p = load_params()
    res: dict = {"quick": quick}
    _stage("strategy ticks (4 strategies)", progress)
    ticks = bench_ticks(seconds=3.0 if quick else 20.0, repeats=1 if quick else 9)
    res["tick_us_per_strategy"] = ticks
    worst = max(ticks, key=lambda s: ticks[s]["median_us"])
    res["tick_us_median"] = ticks[worst]["median_us"]
    res["tick_us_p99"] = max(v["p99_us"] for v in ticks.values())
    res["tick_worst_strategy"] = worst
    tanks = bench_ticks(seconds=3.0 if quick else 20.0, repeats=1 if quick else 5, tanks=True)
    res["tick_us_median_tanks"] = max(v["median_us"] for v in tanks.values())
    _stage("virtual participant steps", progress)
    res.update(bench_participant(3.0 if quick else 20.0))
    _stage("the compiled closed-loop tick without physics", progress)
    res["compiled_tick_us_median"] = bench_compiled_tick(3.0 if quick else 20.0)
    _stage("a whole trial against bare physics", progress)
    res.update(bench_trial(8.0 if quick else 300.0, repeats=1 if quick else 5))
    _stage("a whole trial with energy tanks against bare physics", progress)
    res["trial_over_physics_ratio_tanks"] = bench_trial(
        8.0 if quick else 300.0, repeats=1 if quick else 3, tanks=True)[
        "trial_over_physics_ratio"]
    _stage("a short study on all cores", progress)
    if quick:
        res.update(bench_study(1, ["U+F", "C+F"], 3.0))
    else:
        res.update(bench_study(2, list(STRATEGIES), 300.0))
    res["machine"] = {"cpu": _cpu_model(), "cores": os.cpu_count(),
                      "python": platform.python_version(), "mujoco": mujoco.__version__,
                      "numpy": np.__version__, "fourarm": __version__,
                      "physics_dt_s": p.sim.physics_dt_s, "control_dt_s": p.timing.control_dt_s}
    return res


def format_bench(r: dict) -> str:
    lines = ["quantity                         value",
             "-------------------------------  -----------"]
    for s, v in r["tick_us_per_strategy"].items():
        lines.append(f"tick {s:<4} median / p99 (us)     {v['median_us']:8.1f} / "
                     f"{v['p99_us']:.1f}")
    keys = ["tick_us_median", "tick_us_p99", "tick_us_median_tanks", "participant_us_median",
            "participant_plan_us_median", "participant_legs_us_median",
            "compiled_tick_us_median", "trial_sim_s",
            "trial_wall_s", "trial_loop_wall_s", "physics_wall_s", "trial_over_physics_ratio",
            "loop_over_physics_ratio", "trial_over_physics_ratio_tanks",
            "realtime_factor_1core", "mj_step_us", "study_trials",
            "study_trials_wall_s", "study_outside_trials_wall_s", "study_sim_s",
            "study_trials_per_hour", "peak_rss_mb"]
    for k in keys:
        lines.append(f"{k:<32} {r[k]:11.2f}")
    m = r["machine"]
    lines.append(f"machine: {m['cpu']}, {m['cores']} cores; python {m['python']}, mujoco "
                 f"{m['mujoco']}, numpy {m['numpy']}; physics dt {m['physics_dt_s']} s")
    return "\n".join(lines)


def _bridged_trial(out: Path, mode: str, seconds: float, rate_hz: int, domain: int) -> dict:
    """One ``fourarm run --bridge`` (two processes on loopback) into ``out``: its metrics."""
    cmd = [sys.executable, "-m", "fourarm", "run", "--strategy", "C+F", "--seed", "0",
           "--max-time-s", str(seconds), "--bridge", mode, "--rate-hz", str(rate_hz),
           "--domain-id", str(domain), "--out", str(out), "--quiet"]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode not in (0, 3):
        raise RuntimeError(f"bench --bridge: {' '.join(cmd[2:])} failed: {r.stderr[-800:]}")
    m = json.loads((out / "metrics.json").read_text())
    m["process_wall_s"] = time.perf_counter() - t0
    return m


def bench_bridge(quick: bool = False, progress: bool = True) -> dict:
    """The bridge's figures (issue 15): a lockstep trial's wall time against the same trial
    in process, and realtime trials at 200 Hz and 1 kHz: the controller's tick period (p50,
    p99, max), missed deadlines on both sides, late commands, and the loopback round trip
    from the devices' state to the controller's answer."""
    seconds = 4.0 if quick else 30.0
    res: dict = {"quick": quick, "bridge_trial_s": seconds}
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        _stage("in-process trial (reference)", progress)
        from fourarm.trial.run import run_trial

        p = load_params(strategy="C+F")
        run_trial(p, 0, "default", 1.0)  # compiled before timing
        t0 = time.perf_counter()
        run_trial(p, 0, "default", seconds)
        inproc = time.perf_counter() - t0
        _stage("lockstep trial over the bridge", progress)
        m = _bridged_trial(d / "lockstep", "lockstep", seconds, 200, 171)
        res["lockstep_trial_wall_s"] = m["wall_time_s"]
        res["in_process_trial_wall_s"] = inproc
        res["lockstep_over_in_process_ratio"] = m["wall_time_s"] / inproc
        res["lockstep_tick_period_p50_ms"] = m["bridge"]["period"]["period_p50_ms"]
        for rate in (200, 1000):
            _stage(f"realtime trial over the bridge at {rate} Hz", progress)
            m = _bridged_trial(d / f"rt{rate}", "realtime", seconds, rate, 172)
            b, dev = m["bridge"], m["bridge"]["devices"]
            rt = dev["round_trip_ms"] or {}
            res[f"realtime_{rate}hz"] = {
                "period_p50_ms": b["period"]["period_p50_ms"],
                "period_p99_ms": b["period"]["period_p99_ms"],
                "period_max_ms": b["period"]["period_max_ms"],
                "controller_missed": b["period"]["overruns"],
                "devices_missed": dev["period"]["overruns"],
                "ticks": dev["period"]["ticks"],
                "late_commands": dev["late_commands"],
                "round_trip_p50_ms": rt.get("p50"), "round_trip_p99_ms": rt.get("p99"),
                "round_trip_max_ms": rt.get("max"), "watchdog_events": len(b["events"])}
    res["machine"] = {"cpu": _cpu_model(), "cores": os.cpu_count(),
                      "python": platform.python_version()}
    return res


def format_bridge(r: dict) -> str:
    lines = ["quantity                               value",
             "-------------------------------------  -----------",
             f"lockstep trial wall (s)                {r['lockstep_trial_wall_s']:11.2f}",
             f"in-process trial wall (s)              {r['in_process_trial_wall_s']:11.2f}",
             f"lockstep over in-process ratio         {r['lockstep_over_in_process_ratio']:11.2f}",
             f"lockstep tick period p50 (ms)          {r['lockstep_tick_period_p50_ms']:11.2f}"]
    for rate in (200, 1000):
        v = r[f"realtime_{rate}hz"]
        lines.append(f"realtime {rate} Hz: period p50 / p99 / max {v['period_p50_ms']:.2f} / "
                     f"{v['period_p99_ms']:.2f} / {v['period_max_ms']:.2f} ms; missed "
                     f"{v['controller_missed']} (controller), {v['devices_missed']} (devices) "
                     f"of {v['ticks']}; late commands {v['late_commands']}; round trip p50 / "
                     f"p99 / max {v['round_trip_p50_ms'] or 0:.2f} / "
                     f"{v['round_trip_p99_ms'] or 0:.2f} / {v['round_trip_max_ms'] or 0:.2f} ms")
    m = r["machine"]
    lines.append(f"machine: {m['cpu']}, {m['cores']} cores; python {m['python']}; "
                 f"{r['bridge_trial_s']:g} s trials (C+F)")
    return "\n".join(lines)


def main_bench(as_json: bool, quick: bool, bridge: bool = False) -> int:
    r = bench_bridge(quick) if bridge else run_bench(quick)
    fmt = format_bridge if bridge else format_bench
    print(json.dumps(r, indent=2) if as_json else fmt(r))
    return 0
