"""Load, validate and print parameter sets.

A TOML file overrides any subset of :class:`~fourarm.params.model.Params`, e.g.::

    strategy = "C+F"
    [arm]
    damping_task_n_s_per_m = 120.0
    [grasp]
    window_ticks = 12

Every key is checked before anything is built: an unknown key, a wrong type or a value out of
range raises :class:`~fourarm.errors.ConfigError` with one line naming the key, the value and
what is allowed. Nothing runs with a half-read configuration.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from pathlib import Path
from typing import Any

import tomli_w

from fourarm.errors import ConfigError
from fourarm.params.model import STRATEGIES, Params
from fourarm.textfile import read_text


def _allowed(meta: dict, default: Any) -> str:
    if meta.get("choices"):
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    kind = type(default).__name__
    if isinstance(default, tuple):
        kind = f"a list of {meta.get('length') or len(default)} numbers"
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and hi is not None:
        return f"{kind} in [{lo:g}, {hi:g}]"
    return kind


def _check_number(key: str, value: Any, meta: dict, want_int: bool, default: Any) -> float | int:
    ok_type = isinstance(value, int) if want_int else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type:
        raise ConfigError(f"{key} = {value!r}: expected {_allowed(meta, default)}")
    if not math.isfinite(value):
        raise ConfigError(f"{key} = {value!r}: expected a finite number")
    lo, hi = meta.get("lo"), meta.get("hi")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ConfigError(f"{key} = {value!r}: out of range, expected {_allowed(meta, default)}")
    return int(value) if want_int else float(value)


def _check_value(key: str, value: Any, f: dataclasses.Field, default: Any) -> Any:
    meta = dict(f.metadata)
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{key} = {value!r}: expected true or false")
        return value
    if isinstance(default, str):
        if not isinstance(value, str) or (meta.get("choices") and value not in meta["choices"]):
            raise ConfigError(f"{key} = {value!r}: expected {_allowed(meta, default)}")
        return value
    if isinstance(default, tuple):
        n = meta.get("length") or len(default)
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise ConfigError(f"{key} = {value!r}: expected {_allowed(meta, default)}")
        return tuple(
            _check_number(f"{key}[{i}]", v, meta, False, default) for i, v in enumerate(value)
        )
    return _check_number(key, value, meta, isinstance(default, int), default)


def _build(cls: type, data: dict, prefix: str, base: Any) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(f"{prefix.rstrip('.') or 'config'} = {data!r}: expected a table")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        key = prefix + unknown[0]
        raise ConfigError(
            f"{key}: unknown key; allowed keys here: {', '.join(sorted(fields))}")
    changes = {}
    for name, value in data.items():
        f = fields[name]
        current = getattr(base, name)
        if dataclasses.is_dataclass(current):
            changes[name] = _build(type(current), value, f"{prefix}{name}.", current)
        else:
            changes[name] = _check_value(prefix + name, value, f, current)
    return dataclasses.replace(base, **changes)


def params_from_dict(data: dict, base: Params | None = None) -> Params:
    """Overlay ``data`` (nested dict as read from TOML) on ``base`` (default: Appendix B).

    Raises ConfigError naming the first bad key. The result is validated as a whole too.
    """
    p = _build(Params, data, "", base or Params())
    _check_consistency(p)
    return p


def _check_consistency(p: Params) -> None:
    g = p.grasp
    if g.modulation_b_n <= g.modulation_a_n:
        raise ConfigError(
            f"grasp.modulation_b_n = {g.modulation_b_n!r}: must be greater than "
            f"grasp.modulation_a_n = {g.modulation_a_n!r}")
    for side in ("left", "right"):
        v = getattr(p.arm, f"palm_normal_desired_{side}")
        n = math.sqrt(sum(c * c for c in v))
        if abs(n - 1.0) > 1e-6:
            raise ConfigError(
                f"arm.palm_normal_desired_{side} = {list(v)!r}: must be a unit vector")
    ratio = p.timing.control_dt_s / p.sim.physics_dt_s
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ConfigError(
            f"timing.control_dt_s = {p.timing.control_dt_s!r}: must be a whole multiple of "
            f"sim.physics_dt_s = {p.sim.physics_dt_s!r}")
    for side in ("left", "right"):
        q = getattr(p.sim, f"base_pose_world_{side}")[3:]
        n = math.sqrt(sum(c * c for c in q))
        if abs(n - 1.0) > 1e-6:
            raise ConfigError(
                f"sim.base_pose_world_{side} = {list(getattr(p.sim, f'base_pose_world_{side}'))!r}"
                f": its quaternion [qw, qx, qy, qz] has norm {n:.6g}, expected a unit "
                "quaternion")
    lo, hi = p.safety.workspace_min_m, p.safety.workspace_max_m
    if any(a >= b for a, b in zip(lo, hi, strict=True)):
        raise ConfigError(
            f"safety.workspace_min_m = {list(lo)!r}: must be below safety.workspace_max_m = "
            f"{list(hi)!r} on every axis")
    t = p.passivity
    for key in ("robot_initial_energy_j", "platform_initial_energy_j"):
        if not t.min_energy_j <= getattr(t, key) <= t.max_energy_j:
            raise ConfigError(
                f"passivity.{key} = {getattr(t, key)!r}: must lie between "
                f"passivity.min_energy_j = {t.min_energy_j!r} and passivity.max_energy_j = "
                f"{t.max_energy_j!r}")
    from fourarm.control.stability import stability_problems

    problems = stability_problems(p)
    if problems:
        raise ConfigError(problems[0])


def read_toml(path: str | Path, what: str) -> dict:
    """The TOML file at ``path`` as a dict; ConfigError (one line, naming ``what``, e.g.
    ``--config``) when it is missing, a folder, unreadable, not UTF-8 text or not TOML."""
    text = read_text(path, f"{what} {path}", "TOML")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {path}: not valid TOML ({exc})") from None


def load_params(path: str | Path | None = None, strategy: str | None = None) -> Params:
    """Defaults, then the TOML file at ``path`` (if any), then ``strategy`` (if given)."""
    data: dict = {}
    if path is not None:
        data = read_toml(path, "--config")
    if strategy is not None:
        if strategy not in STRATEGIES:
            raise ConfigError(
                f"--strategy {strategy!r}: expected one of {', '.join(STRATEGIES)}")
        data = {**data, "strategy": strategy}
    return params_from_dict(data)


def params_to_dict(p: Any) -> dict:
    """Nested plain dict (tuples as lists) of a parameter dataclass."""
    out = {}
    for f in dataclasses.fields(p):
        v = getattr(p, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = params_to_dict(v)
        elif isinstance(v, tuple):
            out[f.name] = list(v)
        else:
            out[f.name] = v
    return out


def params_to_toml(p: Params) -> str:
    return tomli_w.dumps(params_to_dict(p))


def params_to_json(p: Params) -> str:
    return json.dumps(params_to_dict(p), indent=2)


def describe(p: Any, prefix: str = "") -> list[tuple[str, Any, str, str]]:
    """Rows (key, value, doc, source) of every parameter, for documentation and --help."""
    rows = []
    for f in dataclasses.fields(p):
        v = getattr(p, f.name)
        if dataclasses.is_dataclass(v):
            rows += describe(v, f"{prefix}{f.name}.")
        else:
            rows.append((prefix + f.name, v, f.metadata.get("doc", ""), f.metadata.get("src", "")))
    return rows
