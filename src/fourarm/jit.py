"""One switch for compiled code: ``@jit`` is ``numba.njit(cache=True)``.

Every hot function of the package (control laws, strategy tick, the participant, the closed
loop) is written once, in a style that numba compiles and Python runs. With the environment
variable ``NUMBA_DISABLE_JIT=1`` numba returns each function unchanged, so the code that
trials run can be stepped through in a debugger, as plain Python (robosuite's
``jit_decorator`` does the same). The machine code is cached on disk next to the sources.
"""

from __future__ import annotations

from numba import config, njit, typeof

jit = njit(cache=True)
# for the small functions of the hot path: inlined into their compiled callers (numba IR), so
# that no call boundary copies the named structs they take; still callable on their own
inline = njit(inline="always")


def specialized(dispatcher, *args):
    """The machine code of ``dispatcher`` for the types of ``args``, callable from Python
    without numba's type resolution on each call (which walks every field of a named tuple,
    ~10 µs for a strategy's structs). For a caller that makes many calls with arguments of
    the same types (the hardware-facing ``SharedControl.step``). Under
    ``NUMBA_DISABLE_JIT=1``, the function itself."""
    if config.DISABLE_JIT:
        return dispatcher
    return dispatcher.compile(tuple(typeof(a) for a in args))
