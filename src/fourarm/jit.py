"""One switch for compiled code: ``@jit`` is ``numba.njit(cache=True)``.

Every hot function of the package (control laws, strategy tick, the participant, the closed
loop) is written once, in a style that numba compiles and Python runs. With the environment
variable ``NUMBA_DISABLE_JIT=1`` numba returns each function unchanged, so the code that
trials run can be stepped through in a debugger, as plain Python (robosuite's
``jit_decorator`` does the same). The machine code is cached on disk next to the sources.
"""

from __future__ import annotations

import numpy as np
from numba import config, njit, typeof

jit = njit(cache=True)
# the same, inlined into its compiled callers at numba's IR level (a function that a hot
# compiled function calls once per tick, split out to be called alone elsewhere)
jit_inline = njit(cache=True, inline="always")


def specialized(dispatcher, *args):
    """The machine code of ``dispatcher`` for the types of ``args``, callable from Python
    without numba's type resolution on each call (which walks every field of a named tuple,
    ~10 µs for a strategy's structs). For a caller that makes many calls with arguments of
    the same types (the hardware-facing ``SharedControl.step``). Under
    ``NUMBA_DISABLE_JIT=1``, the function itself."""
    if config.DISABLE_JIT:
        return dispatcher
    return dispatcher.compile(tuple(typeof(a) for a in args))


# ---------------------------------------------------------------------- the on-disk cache

_checked = False
STAMP_NAME = "fourarm-kernels.sha256"


def compiled_sources(package_dir: str | None = None) -> list[str]:
    """The package's source files that define compiled functions (sorted paths)."""
    import os

    root = package_dir or os.path.dirname(__file__)
    found = []
    for dirpath, _, files in os.walk(root):
        for name in files:
            if name.endswith(".py"):
                path = os.path.join(dirpath, name)
                with open(path, encoding="utf-8") as f:
                    text = f.read()
                if "@jit" in text:
                    found.append(path)
    return sorted(found)


def ensure_fresh_caches(package_dir: str | None = None, cache_dirs=None) -> bool:
    """Flush numba's on-disk cache of the whole package when any compiled source changed.

    numba keys a cached function on its own file only, but the package's entry points compile
    in the code of other files (the strategy tick inlines the laws, the loop the tick and the
    devices, the trial's driver the participant). A digest of every file with compiled
    functions is kept beside the cache; when it differs, every cached function of the package
    is deleted and compiled afresh. Runs once per process, on first use (``SharedControl``,
    ``DigitalTwin``, ``VirtualParticipant``), before any of those entry points is called.
    ``package_dir`` and ``cache_dirs`` replace the real ones in tests. Returns whether it
    flushed."""
    global _checked
    import glob
    import hashlib
    import os

    if package_dir is None and cache_dirs is None:
        if _checked or config.DISABLE_JIT:
            return False
        _checked = True
    root = package_dir or os.path.dirname(__file__)
    sources = compiled_sources(root)
    digest = hashlib.sha256()
    for path in sources:
        digest.update(os.path.relpath(path, root).encode())
        with open(path, "rb") as f:
            digest.update(f.read())
    if cache_dirs is None:
        cache_dirs = sorted({os.path.join(os.path.dirname(p), "__pycache__")
                             for p in sources})
        if config.CACHE_DIR:
            cache_dirs.append(config.CACHE_DIR)
    stamp_dir = config.CACHE_DIR if (config.CACHE_DIR and package_dir is None) else \
        os.path.join(root, "__pycache__")
    stamp = os.path.join(stamp_dir, STAMP_NAME)
    try:
        with open(stamp, encoding="ascii") as f:
            if f.read() == digest.hexdigest():
                return False
    except OSError:
        pass
    try:
        for d in cache_dirs:
            for pattern in ("*.nbi", "*.nbc"):
                for path in glob.glob(os.path.join(d, "**", pattern), recursive=True):
                    os.remove(path)
        os.makedirs(os.path.dirname(stamp), exist_ok=True)
        with open(stamp, "w", encoding="ascii") as f:
            f.write(digest.hexdigest())
    except OSError:  # a read-only install: numba then compiles in memory
        return False
    return True


def as_record(values) -> np.ndarray:
    """A named tuple of numbers and fixed-size arrays as a one-element record array (numpy
    structured dtype, one field per name). Compiled code takes ``rec[0]`` and reads and writes
    its fields by name (``st.step += 1``, ``st.via[i, 2] = z``); a record is passed as one
    pointer, so a struct of a hundred fields costs nothing to pass between functions, unlike
    a named tuple of arrays. In Python ``rec[0]`` is a ``numpy.record`` with the same
    attribute access. Boolean arrays become uint8 (0/1) arrays."""
    fields = []
    for name, v in zip(values._fields, values, strict=True):
        a = np.asarray(v)
        if a.dtype.kind == "b":
            dt = np.bool_ if a.ndim == 0 else np.uint8  # numba: no bool arrays in records
        elif a.dtype.kind in "iu":
            dt = np.int64
        else:
            dt = np.float64
        fields.append((name, dt, a.shape) if a.shape else (name, dt))
    # a plain array whose items are numpy.record (attribute access), without recarray's
    # Python-level indexing
    rec = np.zeros(1, dtype=np.dtype((np.record, np.dtype(fields, align=True))))
    for name, v in zip(values._fields, values, strict=True):
        rec[name][0] = v
    return rec
