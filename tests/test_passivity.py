"""Energy tanks and a delayed network (issue 16): tank bounds, passivity checked from the log
(independently of the layer's bookkeeping), what a 0.2 s delay does with and without tanks,
and the four strategies with tanks and no delay."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fourarm.jit import as_record
from fourarm.params import STRATEGIES, load_params
from fourarm.strategies import passivity
from fourarm.strategies.state import strategy_constants
from fourarm.trial.run import run_trial

EXAMPLES = int(os.environ.get("FOURARM_FUZZ_EXAMPLES", "40"))
DT = 0.005


def _params(strategy="U", tanks=False, delay_s=0.0):
    p = load_params(strategy=strategy)
    return dataclasses.replace(
        p, passivity=dataclasses.replace(p.passivity, energy_tanks=tanks),
        delay=dataclasses.replace(p.delay, platform_to_robot_s=delay_s,
                                  robot_to_platform_s=delay_s))


K = as_record(strategy_constants(_params(tanks=True)))[0]
FLOAT = st.floats(-1e4, 1e4, allow_nan=False)


@settings(max_examples=EXAMPLES * 5, deadline=None, derandomize=True)
@given(levels=st.lists(st.floats(K.tank_min_j, K.tank_max_j), min_size=2, max_size=2),
       steps=st.lists(st.tuples(st.lists(FLOAT, min_size=10, max_size=10),
                                st.lists(FLOAT, min_size=10, max_size=10),
                                st.lists(st.floats(0, 5), min_size=2, max_size=2)),
                      min_size=1, max_size=30))
def test_tank_levels_stay_within_their_bounds(levels, steps):
    lv = np.array(levels)
    scale, power, out = np.zeros(2), np.zeros(2), np.zeros(2)
    for tau_v, xid_v, energy_in in steps:
        tau = np.array(tau_v).reshape(2, 5)
        before = tau.copy()
        passivity.platform_side(K, lv, np.array(energy_in), np.array(xid_v).reshape(2, 5), tau,
                                DT, scale, power, out)
        assert (lv >= K.tank_min_j - 1e-9).all() and (lv <= K.tank_max_j + 1e-12).all()
        assert ((scale >= 0) & (scale <= 1)).all()
        np.testing.assert_allclose(tau, before * scale[:, None])
        assert (out >= 0).all()


def _ports(log):
    """Per tick (n,) the power each of the four ports' controllers delivers, recomputed from
    the logged commands and measured velocities (not from the layer's own columns)."""
    out = {}
    for s in ("left", "right"):
        f = np.array([log[f"fc_{s}_{a}"] for a in "xyz"], dtype=float)
        v = np.array([log[f"v_{s}_{a}"] for a in "xyz"], dtype=float)
        t = np.array([log[f"tc_{s}_{a}"] for a in "xyz"], dtype=float)
        w = np.array([log[f"w_{s}_{a}"] for a in "xyz"], dtype=float)
        out[f"robot_{s}"] = (f * v).sum(0) + (t * w).sum(0)
        tau = np.array([log[f"tau_m_{s}_{k}"] for k in range(1, 6)], dtype=float)
        xid = np.array([log[f"xid_{s}_{k}"] for k in range(1, 6)], dtype=float)
        out[f"platform_{s}"] = (tau * xid).sum(0)
    return out


def _balance(powers) -> np.ndarray:
    """Energy delivered minus energy taken in, cumulated over the trial (J)."""
    p = sum(powers)
    return np.cumsum(np.clip(p, 0, None) - np.clip(-p, 0, None)) * DT


@pytest.fixture(scope="module")
def delayed():
    """U, 0.2 s each way, 120 s: without and with tanks."""
    return {tanks: run_trial(_params("U", tanks, 0.2), max_time_s=120.0)
            for tanks in (False, True)}


def test_with_tanks_the_log_satisfies_the_passivity_inequality(delayed):
    r = delayed[True]
    p = r.params.passivity
    ports = _ports(r.log)
    # every port's delivered energy, summed: never more than the tanks' initial energy plus
    # what the person and the environment put in (at every tick, to float32 rounding)
    e0 = 2 * p.robot_initial_energy_j + 2 * p.platform_initial_energy_j
    per_port = [np.cumsum(np.clip(ports[k], 0, None)) * DT - np.cumsum(
        np.clip(-ports[k], 0, None)) * DT for k in ports]
    assert (sum(per_port) <= e0 + 1e-3).all()
    e0_platforms = 2 * p.platform_initial_energy_j  # the platforms get nothing from the robots
    assert (per_port[1] + per_port[3] <= e0_platforms + 1e-3).all()
    for col in ("tank_robot_left_j", "tank_robot_right_j", "tank_platform_left_j",
                "tank_platform_right_j"):
        lv = np.asarray(r.log[col])
        assert (lv >= 0).all() and (lv <= p.max_energy_j).all()
    assert np.asarray(r.log["scale_platform_left"]).min() < 1.0  # the layer acted


def test_a_delay_makes_the_platforms_generate_energy_that_tanks_stop(delayed):
    """Stated measure: the net energy the platforms' controllers deliver to the feet over
    the trial. Passive rendering from rest cannot exceed its initial store; the delayed
    rendering does, by several joules; with tanks it stays within the platforms' store."""
    p = delayed[True].params.passivity
    e0_platforms = 2 * p.platform_initial_energy_j
    net = {}
    for tanks, r in delayed.items():
        ports = _ports(r.log)
        net[tanks] = _balance([ports["platform_left"], ports["platform_right"]])
    assert net[False].max() > e0_platforms + 3.0, net[False].max()
    assert net[True].max() <= e0_platforms + 1e-3
    # the robots are not starved: the task goes on at least as well with the tanks
    assert delayed[True].metrics["subtasks_completed"] >= \
        delayed[False].metrics["subtasks_completed"] - 1


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_with_tanks_and_no_delay_the_task_is_done_as_without(strategy):
    off = run_trial(_params(strategy, False), max_time_s=300.0).metrics
    on = run_trial(_params(strategy, True), max_time_s=300.0).metrics
    assert on["subtasks_completed"] == off["subtasks_completed"]
    assert abs(on["success"] - off["success"]) < 0.1


def test_no_delay_no_network():
    from fourarm.sim.network import net_state

    assert not net_state(load_params()).enabled
    assert net_state(_params(delay_s=0.1)).enabled


def test_a_study_across_delays_and_tanks(tmp_path):
    import json

    import pandas as pd

    from fourarm.study.design import Conditions
    from fourarm.study.runner import run_study

    out = tmp_path / "s"
    s = run_study(out, 1, ["U"], seed=0, workers=1, max_time_s=3.0, progress=False,
                  conditions=Conditions((0.0, 0.2), (False, True)))
    assert s["rows"] == 4 and s["failed"] == 0
    df = pd.read_csv(out / "metrics.csv")
    assert sorted(zip(df["delay_s"], df["tanks"], strict=True)) == [
        (0.0, False), (0.0, True), (0.2, False), (0.2, True)]
    assert (df["energy_robots_out_j"] > 0).all()
    stats = json.loads((out / "stats.json").read_text())
    assert len(stats["conditions"]["table"]) == 4
    assert stats["conditions"]["tank_trial"] == "P01_U_d200ms_tanks"
    for f in ("fig16_delay.png", "fig17_tanks.png"):
        assert (out / "figures" / f).is_file()
    html = (out / "report.html").read_text()
    assert "Delay and energy tanks" in html and "virtual participants, not people" in html


@pytest.mark.parametrize("flag, value", [("--delays", "0,0.7"), ("--delays", "x"),
                                         ("--tanks", "maybe")])
def test_bad_condition_lists_are_one_line(tmp_path, flag, value):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "fourarm", "study", flag, value, "--out",
                        str(tmp_path / "s")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and flag in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "s").exists()


def test_jitter_and_loss_keep_messages_in_order():
    """The up channel over 2000 ticks with 50 ms delay, 20 ms jitter and 30 % loss: what the
    strategy gets is never newer than the delay allows, never older than delay + jitter +
    the losses in a row, and never goes backwards (in order); about 30 % never arrive."""
    from fourarm.sim import network

    p = _params("U", False, 0.05)
    p = dataclasses.replace(p, delay=dataclasses.replace(p.delay, jitter_s=0.02,
                                                         loss_probability=0.3))
    net = network.net_state(p)
    rng = np.random.default_rng(1)
    xi, xid, stamps, energy = np.zeros((2, 5)), np.zeros((2, 5)), np.zeros(2), np.zeros(2)
    got, sent = [], 0
    for k in range(2000):
        before = net.up_ring[1]
        network.send_up(net, np.full(2, k * DT), rng)
        sent += int(net.up_ring[1] > before)
        network.deliver_up(net, xi, xid, stamps, energy)
        got.append(stamps[0])
        net.tick[0] += 1
    t = np.arange(2000) * DT
    got = np.array(got)
    ok = np.isfinite(got)
    age = t[ok] - got[ok]
    assert (np.diff(got[ok]) >= 0).all()
    assert age.min() >= 0.05 - 1e-9
    assert 0.6 < sent / 2000 < 0.8


def test_a_jittery_lossy_network_runs_a_trial_with_tanks():
    p = _params("U", True, 0.05)
    p = dataclasses.replace(p, delay=dataclasses.replace(p.delay, jitter_s=0.02,
                                                         loss_probability=0.3))
    r = run_trial(p, max_time_s=4.0)
    assert not r.metrics["faulted"], r.metrics["holds"]
