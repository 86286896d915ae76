"""End to end: the virtual participant does the 4A task on the twin (seed 0)."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from fourarm.cli import main
from fourarm.params import load_params
from fourarm.trial.run import run_trial


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["U+F", "C+F"])
def test_force_assisted_strategies_complete_the_task(strategy):
    r = run_trial(load_params(strategy=strategy), seed=0, participant="default")
    m = r.metrics
    assert m["subtasks_completed"] == 8
    assert m["total_time_s"] < 300.0
    assert 0.0 < m["success"] <= 1.0
    for side in ("left", "right"):
        assert m["force_mean_n"][side] > 20.0  # the robots hold ~F_T = 30 N


@pytest.mark.parametrize("strategy", ["U", "U+F", "C", "C+F"])
def test_every_strategy_writes_complete_files(tmp_path, strategy):
    out = tmp_path / strategy
    assert main(["run", "--strategy", strategy, "--max-time-s", "12", "--out", str(out),
                 "--quiet"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    for key in ("strategy", "participant", "seed", "subtasks_completed", "subtask_times_s",
                "efficiency", "falls", "total_time_s", "success", "force_mean_n",
                "force_std_n"):
        assert key in m
    assert len(m["subtask_times_s"]) == 8 and len(m["efficiency"]) == 8
    t = pq.read_table(out / "trial.parquet")
    meta = t.schema.metadata
    assert json.loads(meta[b"base_pose_world_left"]) == [0.0, 0.9, 0.0, 1.0, 0.0, 0.0, 0.0]
    assert b"[arm]" in meta[b"fourarm.config_toml"]
    cols = set(t.column_names)
    for c in ("t_s", "subtask", "mode", "grasped", "coordinated", "force_meas_left_n",
              "force_des_right_n", "x_left_x", "xd_right_z", "vd_left_y", "zo_right_x",
              "q_left_7", "xi_right_5", "tau_d_left_1", "object_z"):
        assert c in cols
    assert t.num_rows == pytest.approx(12 / 0.005, abs=2)
    assert (out / "forces.png").stat().st_size > 10_000
    # units and meanings travel with the columns (fourarm.sim.log_schema)
    assert t.schema.field("force_meas_left_n").metadata[b"unit"] == b"N"
    assert t.schema.field("q_right_3").metadata[b"unit"] == b"rad"
    # the arms stay within the LWR IV+'s joint speed limits (reference-data §3)
    from fourarm.sim.kinematics import VELOCITY_LIMITS_DEG_S

    for side in ("left", "right"):
        q = np.array([t[f"q_{side}_{k}"].to_numpy() for k in range(1, 8)])
        speed = np.abs(np.diff(q, axis=1)) / 0.005
        assert (speed.max(axis=1) < np.radians(VELOCITY_LIMITS_DEG_S)).all()


def test_same_seed_same_metrics():
    a = run_trial(load_params(strategy="U+F"), seed=4, max_time_s=10).metrics
    b = run_trial(load_params(strategy="U+F"), seed=4, max_time_s=10).metrics
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b


def test_bad_cli_input_is_one_line(capsys):
    assert main(["run", "--strategy", "U", "--participant", "/no/such.toml"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--participant" in err
    assert main(["run", "--strategy", "X"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'X'" in err and "U+F" in err


def test_bench_quick_runs_and_reports_every_key(capsys):
    import json as _json

    assert main(["bench", "--quick", "--json"]) == 0
    r = _json.loads(capsys.readouterr().out)
    for k in ("tick_us_median", "tick_us_p99", "participant_us_median", "trial_wall_s",
              "physics_wall_s", "trial_over_physics_ratio", "realtime_factor_1core",
              "study_trials_per_hour", "peak_rss_mb", "machine"):
        assert k in r
    assert set(r["tick_us_per_strategy"]) == {"U", "U+F", "C", "C+F"}
    assert r["study_trials"] == 2 and r["machine"]["cores"] >= 1


def test_rerun_recording_is_written(tmp_path):
    out = tmp_path / "rr"
    assert main(["run", "--strategy", "U+F", "--max-time-s", "2", "--out", str(out), "--quiet",
                 "--rerun"]) == 0
    data = (out / "trial.rrd").read_bytes()
    assert data[:4] == b"RRF2" and len(data) > 20_000
    assert b"world/arm_left" in data and b"signals/force_meas_right_n" in data


def test_min_max_envelope_keeps_every_extreme():
    from fourarm.trial.files import min_max_envelope

    rng = np.random.default_rng(3)
    t = np.arange(20000) * 0.005
    y = rng.normal(size=t.size)
    y[12345] = 40.0  # a one-sample spike must survive
    tb, out = min_max_envelope(t, {"y": y}, bins=1000)
    e = out["y"]
    assert len(tb) == len(e) == 2000 and np.all(np.diff(tb) >= 0)
    assert e.max() == 40.0 and e.min() == y.min()
    edges = np.linspace(0, t.size, 1001).astype(int)
    for k in rng.integers(0, 1000, 20):
        seg = y[edges[k]:edges[k + 1]]
        assert e[2 * k] == seg.min() and e[2 * k + 1] == seg.max()
    t2, out2 = min_max_envelope(t[:100], {"y": y[:100]}, bins=1000)
    assert np.array_equal(t2, t[:100]) and np.array_equal(out2["y"], y[:100])


def test_trial_files_do_not_import_pandas(tmp_path):
    """A trial worker writes its files without pandas (pyarrow would import it: ~50 MB of
    memory and ~0.4 s per process), and the parquet keeps its column types."""
    import subprocess
    import sys

    code = (
        "import sys; from pathlib import Path\n"
        "from fourarm.params import load_params\n"
        "from fourarm.trial.run import run_trial_to_dir\n"
        f"run_trial_to_dir(load_params(strategy='U+F'), Path({str(tmp_path)!r}) / 't', "
        "max_time_s=0.5)\n"
        "print('pandas' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip().splitlines()[-1]
    assert out == "False"
    schema = pq.read_schema(tmp_path / "t" / "trial.parquet")
    assert str(schema.field("t_s").type) == "double"
    assert str(schema.field("grasped").type) == "bool"
    assert str(schema.field("mode").type) == "string"
    assert str(schema.field("subtask").type) == "int64"
    assert str(schema.field("force_meas_left_n").type) == "float"
