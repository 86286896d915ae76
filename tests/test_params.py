import json
import math

import pytest

from fourarm.cli import main
from fourarm.errors import ConfigError
from fourarm.params import Params, load_params, params_from_dict, params_to_dict, params_to_toml


def test_defaults_are_appendix_b():
    p = Params()
    assert p.timing.control_dt_s == 0.005
    assert p.arm.damping_task_n_s_per_m == 150.0
    assert p.arm.orientation_stiffness_nm_per_rad == (15.0, 15.0, 15.0)
    assert p.arm.orientation_damping_nm_s_per_rad == (2.0, 2.0, 2.0)
    assert p.platform.stiffness_printed == (0, 0, 0, 3500, 1000)
    assert p.platform.damping_printed == (3, 5, 20, 60, 30)
    assert p.grasp.threshold_n == 5.0 and p.grasp.window_ticks == 10
    assert p.coordination.center_gain_per_s == (3, 3, 3)
    assert p.coordination.fetch_tolerance_m == 0.07
    assert p.arm.attractor_offset_m == (-0.5, 0.45, 0.2)


def test_platform_gain_reading_fits_motor_limits():
    p = Params().platform
    k = p.stiffness_si()
    # roll spring at the joint limit stays inside the 7 N·m motor
    assert k[3] * p.joint_limit[3] < p.effort_limit[3]
    assert math.isclose(k[3], 3.5) and math.isclose(k[4], 1.0)


def test_toml_roundtrip_and_override(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('strategy = "C"\n[grasp]\nwindow_ticks = 12\n')
    p = load_params(f)
    assert p.strategy == "C" and p.grasp.window_ticks == 12
    again = load_params(None)
    assert again.grasp.window_ticks == 10
    f2 = tmp_path / "all.toml"
    f2.write_text(params_to_toml(p))
    assert load_params(f2) == p


@pytest.mark.parametrize("data, needle", [
    ({"arm": {"nope": 1}}, "arm.nope: unknown key"),
    ({"arm": {"damping_task_n_s_per_m": "x"}}, "arm.damping_task_n_s_per_m = 'x'"),
    ({"arm": {"damping_task_n_s_per_m": -3.0}}, "out of range"),
    ({"grasp": {"window_ticks": 2.5}}, "grasp.window_ticks = 2.5"),
    ({"arm": {"attractor_gain_per_s": [1, 2]}}, "a list of 3 numbers"),
    ({"strategy": "Z"}, "one of 'U', 'U+F', 'C', 'C+F'"),
    ({"grasp": {"modulation_a_n": 20.0}}, "must be greater than"),
    ({"timing": {"control_dt_s": 0.0045}}, "whole multiple"),
    ({"coordination": {"latch_center_offset": 1}}, "true or false"),
])
def test_bad_config_names_key_value_and_allowed(data, needle):
    with pytest.raises(ConfigError) as ei:
        params_from_dict(data)
    msg = str(ei.value)
    assert needle in msg and "\n" not in msg


def test_cli_params_json_and_bad_file(tmp_path, capsys):
    assert main(["params", "--strategy", "C+F", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["strategy"] == "C+F" and out == params_to_dict(load_params(strategy="C+F"))
    bad = tmp_path / "bad.toml"
    bad.write_text("[arm]\nd1 = 3\n")
    assert main(["params", "--config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "arm.d1" in err
    assert main(["params", "--config", str(tmp_path / "missing.toml")]) == 2


def test_params_describe_lists_every_parameter_with_its_source(capsys):
    assert main(["params", "--strategy", "C", "--describe"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "strategy = 'C'  # U, U+F, C or C+F [§2.3]" in lines
    d1 = [x for x in lines if x.startswith("arm.damping_task_n_s_per_m = 150.0")]
    assert len(d1) == 1 and "d1 of eq. 3" in d1[0] and "[Appendix B]" in d1[0]
    assert len(lines) > 60
