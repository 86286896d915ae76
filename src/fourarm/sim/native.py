"""MuJoCo's C functions for compiled code, with the Python bindings as the fallback.

Compiled (numba), :func:`mj_step` and :func:`mat_to_quat` call libmujoco directly, so that no
Python runs between physics steps; under ``NUMBA_DISABLE_JIT=1`` the same names call the
``mujoco`` bindings, so the production path runs, and can be debugged, as plain Python.
libmujoco is made visible to numba's linker on first use (:func:`ensure_loaded`), never at
import.
"""

from __future__ import annotations

import glob
import os
import weakref

import mujoco
import numpy as np
from numba import config, types

from fourarm.jit import ensure_fresh_caches, jit

PYTHON_MODE = bool(config.DISABLE_JIT)
_loaded: bool | None = None
# the twins of this process by the address of their mjData (the Python fallback of mj_step)
_DATA = weakref.WeakValueDictionary()


def ensure_loaded() -> bool:
    """Make libmujoco's symbols visible to numba's linker (once); False where it cannot be
    found (then only the Python mode can step the physics)."""
    global _loaded
    ensure_fresh_caches()
    if _loaded is None:
        import llvmlite.binding as llvm

        here = os.path.dirname(mujoco.__file__)
        _loaded = False
        for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco*.dll"):
            found = sorted(glob.glob(os.path.join(here, pattern)))
            if found:
                llvm.load_library_permanently(found[0])
                _loaded = True
                break
    return _loaded


class _Pair:
    """A model and its data, held for the Python fallback of :func:`mj_step`."""

    def __init__(self, model, data):
        self.model, self.data = model, data


def register(model, data) -> _Pair:
    """Let :func:`mj_step` find ``model`` and ``data`` by address in Python mode, for as long
    as the caller keeps the returned object."""
    pair = _Pair(model, data)
    _DATA[data._address] = pair
    return pair


if PYTHON_MODE:
    def mj_step(model_ptr: int, data_ptr: int) -> None:
        pair = _DATA[data_ptr]
        mujoco.mj_step(pair.model, pair.data)

    def mat_to_quat(quat_out: np.ndarray, xmat: np.ndarray, row: int) -> None:
        mujoco.mju_mat2Quat(quat_out, xmat[row])
else:
    # pointers are passed as integers (same register class on x86-64 and arm64)
    _mj_step = types.ExternalFunction("mj_step", types.void(types.intp, types.intp))
    _mju_mat2quat = types.ExternalFunction("mju_mat2Quat", types.void(types.intp, types.intp))

    @jit
    def mj_step(model_ptr: int, data_ptr: int) -> None:
        """One physics step (``mujoco.mj_step``) of the model and data at these addresses."""
        _mj_step(model_ptr, data_ptr)

    @jit
    def mat_to_quat(quat_out: np.ndarray, xmat: np.ndarray, row: int) -> None:
        """``quat_out`` (4,) wxyz of the rotation matrix ``xmat[row]`` (9,), as
        ``mujoco.mju_mat2Quat``."""
        _mju_mat2quat(quat_out.ctypes.data, xmat.ctypes.data + row * 9 * 8)
