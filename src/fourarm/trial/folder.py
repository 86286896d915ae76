"""A trial's folder as a whole: written beside its destination, verified by a manifest, and
swapped in by renames, so that a folder is always either a complete trial or absent.

- :func:`check_out_dir`: before any simulation, the ``--out`` path is usable (not a file, not
  under a file, writable, not someone's unrelated folder); it returns the temporary sibling
  the trial is written into.
- :func:`write_manifest`: written last, it holds the SHA-256 of every file of the trial, the
  trial's spec (for a study) and the log's row count.
- :func:`verify_trial`: what ``--resume`` trusts: the manifest parses, matches the spec, every
  file is there with its digest, ``metrics.json`` is a metrics object. Anything else names the
  reason, and the trial is run again.
- :func:`replace_dir`: the old folder (if any) is renamed aside, the new one renamed into its
  place, the old one removed: a SIGINT or SIGKILL at any point leaves either the old or the new
  trial under the name, never a mix.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

from fourarm.errors import ConfigError

MANIFEST = "manifest.json"
MANIFEST_FORMAT = 1
TRIAL_MARKERS = (MANIFEST, "metrics.json", "trial.parquet", "failed.json")
# metrics.json fields a study reads, with the types they must have
REQUIRED_METRICS = {"subtasks_completed": int, "falls": int, "success": (int, float),
                    "total_time_s": (int, float), "subtask_times_s": list, "efficiency": list,
                    "force_mean_n": dict, "force_std_n": dict}


def digest(path: Path) -> str:
    """SHA-256 of a file (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _tmp_sibling(out: Path) -> Path:
    return out.parent / f".{out.name}.tmp-{os.getpid()}"


def check_out_dir(out: Path, what: str = "--out") -> Path:
    """Check that ``out`` can receive a trial, before any work: raises ConfigError (one line)
    when it is a file, lies under a file, is an existing folder that is not a trial's (its
    files would be lost) or cannot be written. Creates and returns the empty temporary
    sibling folder the trial is written into."""
    out = Path(out)
    for parent in [out, *out.parents]:
        if parent.exists() and not parent.is_dir():
            where = "is a file" if parent == out else f"lies under the file {parent}"
            raise ConfigError(f"{what} {out}: {where}; give a folder")
    if out.exists() and any(out.iterdir()) and not any((out / m).exists()
                                                       for m in TRIAL_MARKERS):
        raise ConfigError(f"{what} {out}: an existing folder that holds no trial; its files "
                          "would be replaced, give a new or a trial's folder")
    tmp = _tmp_sibling(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        probe = tmp / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"{what} {out}: cannot write there ({exc.strerror or exc})") from None
    return tmp


def write_manifest(folder: Path, spec: dict | None, rows: int | None) -> None:
    """The manifest of ``folder``'s files (written last, atomically)."""
    folder = Path(folder)
    files = {p.name: digest(p) for p in sorted(folder.iterdir())
             if p.is_file() and p.name != MANIFEST and not p.name.endswith(".tmp")}
    manifest = {"format": MANIFEST_FORMAT, "spec": spec, "rows": rows, "files": files}
    tmp = folder / (MANIFEST + ".tmp")
    tmp.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, folder / MANIFEST)


def read_json(path: Path) -> tuple[object, str]:
    """(value, '') or (None, why it cannot be read)."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8")), ""
    except FileNotFoundError:
        return None, f"no {Path(path).name}"
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        return None, f"{Path(path).name} unreadable ({type(exc).__name__})"


def check_metrics(m: object) -> str:
    """'' when ``m`` is a trial's metrics object, else why not."""
    if not isinstance(m, dict):
        return "metrics.json is not an object"
    for key, kind in REQUIRED_METRICS.items():
        if key not in m:
            return f"metrics.json lacks {key}"
        if isinstance(m[key], bool) or not isinstance(m[key], kind):
            return f"metrics.json: {key} = {m[key]!r} has the wrong type"
    if not 0.0 <= float(m["success"]) <= 1.0 or m["falls"] < 0:
        return "metrics.json holds impossible values"
    return ""


def verify_trial(folder: Path, spec: dict | None = None) -> str:
    """'' when ``folder`` holds a complete, unaltered trial (of ``spec``, if given), else the
    reason it cannot be trusted."""
    folder = Path(folder)
    if not folder.is_dir():
        return "not run"
    if (folder / "failed.json").exists():
        return "failed before"
    manifest, why = read_json(folder / MANIFEST)
    if why:
        return why
    if not isinstance(manifest, dict) or manifest.get("format") != MANIFEST_FORMAT or \
            not isinstance(manifest.get("files"), dict):
        return "manifest.json malformed"
    if spec is not None and manifest.get("spec") != spec:
        return "manifest.json is of another trial spec"
    for name, want in manifest["files"].items():
        path = folder / str(name)
        if not path.is_file():
            return f"{name} missing"
        if digest(path) != want:
            return f"{name} differs from its manifest digest"
    if "metrics.json" not in manifest["files"]:
        return "manifest lists no metrics.json"
    m, why = read_json(folder / "metrics.json")
    return why or check_metrics(m)


def replace_dir(tmp: Path, final: Path) -> None:
    """Rename the complete folder ``tmp`` to ``final``, replacing what was there as a whole
    (old folder renamed aside first, removed last)."""
    tmp, final = Path(tmp), Path(final)
    old = final.parent / f".{final.name}.old-{os.getpid()}"
    shutil.rmtree(old, ignore_errors=True)
    if final.exists():
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)


def stale_siblings(folder: Path) -> list[Path]:
    """Temporary and set-aside folders left in ``folder`` by interrupted writers."""
    folder = Path(folder)
    found = []
    for pattern in (".*.tmp-*", ".*.old-*", "*.tmp-*"):
        found += [p for p in folder.glob(pattern) if p.is_dir()]
    return sorted(set(found))
