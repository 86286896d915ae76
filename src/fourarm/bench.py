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
import tempfile
import time
from pathlib import Path

import numpy as np

from fourarm.params import STRATEGIES, load_params


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _record(strategy: str, seconds: float):
    """Observations and percepts of a short closed-loop trial with the default participant."""
    from fourarm.operator.participant import VirtualParticipant
    from fourarm.operator.population import ParticipantParams
    from fourarm.sim.loop import ClosedLoop

    p = load_params(strategy=strategy)
    loop = ClosedLoop(p, VirtualParticipant(ParticipantParams(), p, 0), max_time_s=seconds)
    obs, percepts = [], []
    step = loop.strategy.step
    act = loop.operator.act

    def rec_step(state, o, dt):
        obs.append(o)
        return step(state, o, dt)

    def rec_act(pc, rng):
        percepts.append(pc)
        return act(pc, rng)

    loop.strategy.step = rec_step
    loop.operator.act = rec_act
    loop.run()
    return p, obs, percepts


def bench_ticks(seconds: float, repeats: int) -> dict:
    """``SharedControl.step`` per strategy over observations recorded in a closed-loop trial.
    ``repeats`` rounds, each timing one pass per strategy in turn (interleaved, so that a slow
    spell of the machine hits one round, not one strategy); per strategy the round with the
    lowest median is reported (its median and 99th percentile: the minimum is the usual
    estimate of a cost under interference, as for the trial), ``rounds_median_us`` lists
    every round's median."""
    from fourarm.strategies import SharedControl

    runs = {}
    for s in STRATEGIES:
        p, obs, _ = _record(s, seconds)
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


def bench_participant(seconds: float) -> dict:
    """One step of the virtual participant, per control tick, over recorded percepts: its
    planning layer once per planning period plus the legs every tick.

    Compiled (what trials run): blocks of 25 planning periods, each one compiled call
    (``fastloop.replay_participant``, its call overhead included, ~0.2 µs per tick);
    ``participant_us_median`` is the median over blocks of the per-tick cost,
    ``participant_plan_us_median`` the same blocks without the legs per planning update,
    ``participant_legs_us_median`` the difference per tick. The readable Python planning
    layer (``VirtualParticipant.plan``), per update: ``participant_python_plan_us_median``,
    with the compiled legs per tick: ``participant_python_us_median``."""
    from fourarm.operator import fastplan
    from fourarm.operator.participant import VirtualParticipant
    from fourarm.operator.population import ParticipantParams
    from fourarm.sim.fastloop import legs_tick, replay_participant

    p, _, percepts = _record("C+F", seconds)
    bufs = np.array([fastplan.percept_buffer(pc) for pc in percepts])
    xi = np.array([pc.xi for pc in percepts])
    xid = np.array([pc.xi_dot for pc in percepts])

    def compiled_blocks(with_legs: bool) -> tuple[list[float], int]:
        vp = VirtualParticipant(ParticipantParams(), p, 0)
        every = vp.plan_every
        block = max(every, min(25, len(percepts) // (2 * every)) * every)
        s = fastplan.pack(vp, np.zeros(6), len(percepts) // every + 2)
        scal, vec = vp.legs_constants()
        fat = vp.fatigue
        legs = (scal, vec, vp.activation, fat.m_a, fat.m_f, fat.m_r, fat.f, fat.r, vp.leg_acc)
        times = []
        for k0 in range(0, len(percepts) - block + 1, block):
            sl = slice(k0, k0 + block)
            t0 = time.perf_counter_ns()
            replay_participant(s, bufs[sl], xi[sl], xid[sl], *legs, vp.rng, vp.leg_rng, every,
                               with_legs)
            times.append((time.perf_counter_ns() - t0) / block / 1e3)
        return times, every

    compiled_blocks(True)  # load the compiled code
    with_legs, every = compiled_blocks(True)
    plan_only, _ = compiled_blocks(False)
    skip = min(2, len(with_legs) // 2)
    tick_us = float(np.median(with_legs[skip:]))
    plan_tick_us = float(np.median(plan_only[skip:]))
    res = {"participant_us_median": tick_us, "participant_plan_us_median": plan_tick_us * every,
           "participant_legs_us_median": tick_us - plan_tick_us,
           "participant_plan_every_ticks": every}

    vp = VirtualParticipant(ParticipantParams(), p, 0)
    scal, vec = vp.legs_constants()
    out = np.zeros((2, 5))
    per_tick, plans = [], []
    for k0 in range(0, len(percepts) - every + 1, every):
        t0 = time.perf_counter_ns()
        vp.plan(percepts[k0])
        t1 = time.perf_counter_ns()
        for j in range(every):
            pc = percepts[k0 + j]
            fat = vp.fatigue
            legs_tick(pc.xi, pc.xi_dot, vp.xi_eq, scal, vec, vp.activation, fat.m_a, fat.m_f,
                      fat.m_r, fat.f, fat.r, vp.leg_noise[j], out, vp.leg_acc)
        t2 = time.perf_counter_ns()
        plans.append(t1 - t0)
        per_tick.append((t2 - t0) / every)
    skip = min(20, len(per_tick) // 2)
    res["participant_python_plan_us_median"] = float(np.median(plans[skip:]) / 1e3)
    res["participant_python_us_median"] = float(np.median(per_tick[skip:]) / 1e3)
    return res


def bench_compiled_tick(seconds: float) -> float:
    """The compiled closed-loop tick without the physics (ports, strategy, legs, log row),
    per tick, in chunks of one planning period (µs)."""
    from fourarm.operator.participant import VirtualParticipant
    from fourarm.operator.population import ParticipantParams
    from fourarm.sim import fastloop
    from fourarm.sim.loop import ClosedLoop

    p = load_params(strategy="C+F")
    loop = ClosedLoop(p, VirtualParticipant(ParticipantParams(), p, 0), max_time_s=seconds)
    loop.advance(loop.n_ticks // 2)  # a state in the middle of the task
    drv, op = loop.fast_driver(), loop.operator
    drv.gi[fastloop.G_SUBSTEPS] = 0  # physics off: the same tick again and again
    noise = np.zeros((op.plan_every, 2, 2, 5))
    samples = []
    for _ in range(2000):
        drv.ist[fastloop.I_LOG_N] = 0
        t0 = time.perf_counter_ns()
        drv.run(op.plan_every, None, noise, 0)
        samples.append((time.perf_counter_ns() - t0) / op.plan_every)
    return float(np.median(np.array(samples[100:])) / 1e3)


def _trial_against_physics(p, d: Path, k: int, max_time_s: float) -> dict:
    import copy

    from fourarm.sim import fastloop
    from fourarm.trial.run import run_trial_to_dir

    cap: dict = {}

    def record(loop):
        cap["data0"] = copy.copy(loop.twin.data)
        cap["inputs"] = loop.fast_driver().record_inputs()
        cap["loop"] = loop

    t0 = time.perf_counter()
    r = run_trial_to_dir(p, d / f"t{k}", seed=0, max_time_s=max_time_s, on_loop=record)
    trial_wall = time.perf_counter() - t0
    loop = cap["loop"]
    n_ticks = loop.log.n
    tw, d0, drv = loop.twin, cap["data0"], loop.fast_driver()
    obj = tw.object_body if tw.has_object else -1
    lazy = bool(drv.gi[fastloop.G_LAZY_SENSORS])
    warm = copy.copy(d0)
    fastloop.replay_inputs(tw.model._address, warm._address, warm.ctrl, warm.xfrc_applied,
                           cap["inputs"], 1, obj, tw.substeps, lazy, drv.opt_flags)  # compile
    t0 = time.perf_counter()
    fastloop.replay_inputs(tw.model._address, d0._address, d0.ctrl, d0.xfrc_applied,
                           cap["inputs"], n_ticks, obj, tw.substeps, lazy, drv.opt_flags)
    physics = time.perf_counter() - t0
    sim_s = n_ticks * p.timing.control_dt_s
    return {"trial_sim_s": sim_s, "trial_wall_s": trial_wall, "physics_wall_s": physics,
            "trial_over_physics_ratio": trial_wall / physics,
            "realtime_factor_1core": sim_s / trial_wall,
            "trial_loop_wall_s": r.wall_s, "loop_over_physics_ratio": r.wall_s / physics,
            "mj_step_us": physics / (n_ticks * tw.substeps) * 1e6,
            "physics_replay_max_abs_diff": float(np.max(np.abs(d0.qpos - tw.data.qpos)))}


def bench_trial(max_time_s: float, repeats: int = 3) -> dict:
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
    import subprocess
    import sys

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
        import sys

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
    _stage("virtual participant steps", progress)
    res.update(bench_participant(3.0 if quick else 20.0))
    _stage("the compiled closed-loop tick without physics", progress)
    res["compiled_tick_us_median"] = bench_compiled_tick(3.0 if quick else 20.0)
    _stage("a whole trial against bare physics", progress)
    res.update(bench_trial(8.0 if quick else 300.0, repeats=1 if quick else 5))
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
    keys = ["tick_us_median", "tick_us_p99", "participant_us_median",
            "participant_plan_us_median", "participant_legs_us_median",
            "participant_python_plan_us_median", "compiled_tick_us_median", "trial_sim_s",
            "trial_wall_s", "trial_loop_wall_s", "physics_wall_s", "trial_over_physics_ratio",
            "loop_over_physics_ratio", "realtime_factor_1core", "mj_step_us", "study_trials",
            "study_trials_wall_s", "study_outside_trials_wall_s", "study_sim_s",
            "study_trials_per_hour", "peak_rss_mb"]
    for k in keys:
        lines.append(f"{k:<32} {r[k]:11.2f}")
    m = r["machine"]
    lines.append(f"machine: {m['cpu']}, {m['cores']} cores; python {m['python']}, mujoco "
                 f"{m['mujoco']}, numpy {m['numpy']}; physics dt {m['physics_dt_s']} s")
    return "\n".join(lines)


def main_bench(as_json: bool, quick: bool) -> int:
    r = run_bench(quick)
    print(json.dumps(r, indent=2) if as_json else format_bench(r))
    return 0
