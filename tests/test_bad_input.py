"""Every bad input gets one line, never a traceback, before any work is done (issue 13 §3)."""

from __future__ import annotations

import dataclasses
import math
import os
import re
import subprocess
import sys
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fourarm.errors import ConfigError
from fourarm.params import Params, params_from_dict
from fourarm.study.questionnaires import ITEM_COLUMNS, read_answers, write_template

EXAMPLES = int(os.environ.get("FOURARM_FUZZ_EXAMPLES", "40"))


def _cli(*args, timeout=120):
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "fourarm", *args], capture_output=True,
                       text=True, timeout=timeout)
    return r, time.monotonic() - t0


def _one_line_error(r, *words):
    assert r.returncode == 2, (r.returncode, r.stderr[-1500:])
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fourarm: error:"), r.stderr
    for w in words:
        assert w in lines[0], lines[0]


# ------------------------------------------------------------------ files


@pytest.mark.parametrize("flag", ["--config", "--participant"])
@pytest.mark.parametrize("kind", ["binary", "folder", "latin1"])
def test_bad_config_or_participant_files(tmp_path, flag, kind):
    path = tmp_path / "f.toml"
    if kind == "binary":
        path.write_bytes(b"\x7fELF\x00\x01\x02" * 20)
    elif kind == "latin1":
        path.write_bytes("name = 'Jos\xe9'\n".encode("latin-1"))
    else:
        path.mkdir()
    out = tmp_path / "out"
    r, _ = _cli("run", "--strategy", "U", "--max-time-s", "1", flag, str(path), "--out",
                str(out), "--quiet")
    _one_line_error(r, flag)
    assert not out.exists()  # nothing created before the inputs were validated


def test_a_participant_name_with_maths_text(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text('name = "P$1$"\n')
    out = tmp_path / "out"
    r, _ = _cli("run", "--strategy", "U", "--max-time-s", "1", "--participant", str(p),
                "--out", str(out), "--quiet")
    _one_line_error(r, "participant.name")
    assert not out.exists()


@pytest.mark.parametrize("where", ["file", "under_file", "unwritable", "foreign"])
def test_a_bad_out_is_refused_before_simulating(tmp_path, where):
    f = tmp_path / "a_file"
    f.write_text("x")
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("precious")
    out = {"file": f, "under_file": f / "sub", "unwritable": "/proc/fourarm-out",
           "foreign": foreign}[where]
    r, wall = _cli("run", "--strategy", "U", "--max-time-s", "300", "--out", str(out),
                   "--quiet")
    _one_line_error(r, "--out")
    assert wall < 60.0  # a 300 s trial would take minutes: refused before simulating
    assert (foreign / "thesis.tex").read_text() == "precious"


@pytest.mark.parametrize("quat, word", [((0, 0, 0, 0), "norm 0"), ((1, 1, 0, 0), "norm 1.41")])
def test_base_pose_quaternions_must_be_unit(quat, word):
    with pytest.raises(ConfigError, match=f"sim.base_pose_world_left .*{word}"):
        params_from_dict({"sim": {"base_pose_world_left": [0.0, 0.9, 0.0, *quat]}})


# ------------------------------------------------------------------ questionnaires


def _answers(tmp_path, rows, header=None):
    header = header or ["participant", "strategy", *ITEM_COLUMNS]
    lines = [",".join(header)] + [",".join(r) for r in rows]
    path = tmp_path / "q.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def _row(pid="P01", strategy="U", value="3"):
    return [pid, strategy, *[value] * len(ITEM_COLUMNS)]


PARTS, STRATS = ["P01", "P02"], ["U", "U+F", "C", "C+F"]


@pytest.mark.parametrize("content, words", [
    (b"", "empty file"),
    (b"participant,strategy," + ",".join(ITEM_COLUMNS).encode() + b"\n", "no answers"),
    (b"\x89PNG\r\n\x1a\n\x00\x00", "binary"),
])
def test_empty_header_only_or_binary_answers(tmp_path, content, words):
    path = tmp_path / "q.csv"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=words):
        read_answers(path, PARTS, STRATS)


def test_duplicate_and_conflicting_rows(tmp_path):
    same = _answers(tmp_path, [_row(), _row("P02"), _row()])
    with pytest.raises(ConfigError, match="line 4 repeats line 2"):
        read_answers(same, PARTS, STRATS)
    other = _answers(tmp_path, [_row(), _row(value="4")])
    with pytest.raises(ConfigError, match="line 3 contradicts line 2"):
        read_answers(other, PARTS, STRATS)


@pytest.mark.parametrize("pid, strategy, words", [
    ("P99", "U", "participant 'P99' is not in this study"),
    ("P01", "X", "strategy 'X' is not one of"),
    ("P01", "u+f", "strategy 'u+f' is not one of"),
])
def test_unknown_participants_and_strategies(tmp_path, pid, strategy, words):
    path = _answers(tmp_path, [_row(), _row(pid, strategy)])
    with pytest.raises(ConfigError, match="line 3: " + re.escape(words)):
        read_answers(path, PARTS, STRATS)


def test_an_unfilled_template_fails(tmp_path):
    path = tmp_path / "t.csv"
    write_template(path, PARTS, STRATS)
    with pytest.raises(ConfigError, match="line 2 .*no answer at all"):
        read_answers(path, PARTS, STRATS)


def test_a_text_cell_is_blamed_on_its_own_line(tmp_path):
    rows = [_row(p, s) for p in PARTS for s in STRATS]  # lines 2..9
    rows[7][2 + 1] = "three"  # line 9
    path = _answers(tmp_path, rows)
    with pytest.raises(ConfigError, match=f"{ITEM_COLUMNS[1]} on line 9 = 'three'"):
        read_answers(path, PARTS, STRATS)


def test_good_answers_still_read(tmp_path):
    path = _answers(tmp_path, [_row(p, s) for p in PARTS for s in STRATS])
    df = read_answers(path, PARTS, STRATS)
    assert len(df) == 8 and (df[ITEM_COLUMNS] == 3.0).all().all()


# ------------------------------------------------------------------ every config field


def _fields(obj, prefix=""):
    out = []
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out += _fields(v, f"{prefix}{f.name}.")
        else:
            out.append((prefix + f.name, v, dict(f.metadata)))
    return out


FIELDS = _fields(Params())


def _bad_values(field):
    key, default, meta = field
    lo, hi = meta.get("lo"), meta.get("hi")
    wrong_type = st.sampled_from(["text", [1, 2], {"a": 1}])
    if isinstance(default, bool):
        return st.one_of(wrong_type, st.integers(-3, 3), st.floats(allow_nan=True))
    if isinstance(default, str):
        return st.one_of(st.text(max_size=8).filter(lambda t: t not in meta.get("choices", ())),
                         st.integers(), st.booleans())
    bad_numbers = [st.just(math.nan), st.just(math.inf), st.just(-math.inf), st.booleans()]
    if hi is not None:
        bad_numbers.append(st.floats(min_value=hi, exclude_min=True, allow_infinity=False,
                                     allow_nan=False))
    if lo is not None:
        bad_numbers.append(st.floats(max_value=lo, exclude_max=True, allow_infinity=False,
                                     allow_nan=False))
    if isinstance(default, tuple):
        n = meta.get("length") or len(default)
        good = [float(x) for x in default]
        one_bad = st.tuples(st.integers(0, n - 1), st.one_of(*bad_numbers, st.just("x"))).map(
            lambda iv: [iv[1] if k == iv[0] else good[k] for k in range(n)])
        return st.one_of(one_bad, st.just(good[:-1]), st.just(good + [0.0]), st.just("text"),
                         st.just(1.0))
    if isinstance(default, int):
        bad_numbers.append(st.floats(0.1, 0.9).map(lambda x: (lo or 0) + x))  # not whole
    return st.one_of(*bad_numbers, st.just("text"), st.just([1.0]))


def _nested(key, value):
    d = value
    for part in reversed(key.split(".")):
        d = {part: d}
    return d


@settings(max_examples=max(EXAMPLES * 10, len(FIELDS)), deadline=None, derandomize=True)
@given(data=st.data())
def test_fuzz_every_config_field_is_rejected_with_its_key(data):
    field = data.draw(st.sampled_from(FIELDS))
    value = data.draw(_bad_values(field))
    with pytest.raises(ConfigError) as e:
        params_from_dict(_nested(field[0], value))
    assert str(e.value).startswith(field[0]), (field[0], value, str(e.value))
    assert "\n" not in str(e.value)
