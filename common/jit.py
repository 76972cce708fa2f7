"""Compiled kernels: the one module that imports numba.

The 1 kHz tick is mostly small array arithmetic (3-vectors, 6×7 Jacobians, 6×50 weights), where
numpy's per-call overhead (about 1 µs a call) costs far more than the arithmetic. The hot parts
of the pure modules are written as plain loops in ``@kernel`` functions, compiled once by numba
and cached on disk.

The cache lives inside the Python environment (``<sys.prefix>/numba-cache``) unless
``NUMBA_CACHE_DIR`` says otherwise, so a kernel is compiled once per environment: the first
``import`` after an install compiles (tens of seconds on a slow 2-core machine), every later
process loads the machine code in milliseconds. Every kernel is given its signature, so it is
compiled (or loaded) when its module is imported, before any control loop starts, and never in
one: a call with other argument types is an error, not a compile.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path


def _cache_dir() -> str | None:
    """``<sys.prefix>/numba-cache`` if the environment is writable, else None (numba's own)."""
    path = Path(sys.prefix) / "numba-cache"
    try:
        path.mkdir(exist_ok=True)
    except OSError:
        return None
    return str(path) if os.access(path, os.W_OK) else None


if "NUMBA_CACHE_DIR" not in os.environ:
    _dir = _cache_dir()
    if _dir is not None:
        os.environ["NUMBA_CACHE_DIR"] = _dir

import numba  # noqa: E402  (after NUMBA_CACHE_DIR is set)
from numba import types  # noqa: E402

# Signature names: numba's (f8, i8, b1, f8[::1] a C-contiguous array, f8[:] any layout…) and,
# for arrays the kernel only reads, ``in1`` (1-D float64, any layout) and ``bytes1`` (1-D
# uint8, contiguous): these accept read-only arrays too (a decoded message's vectors, a view
# of received bytes).
_NAMES = {
    **types.__dict__,
    "in1": types.Array(types.float64, 1, "A", readonly=True),
    "bytes1": types.Array(types.uint8, 1, "C", readonly=True),
}


def cache_is_empty() -> bool:
    """Whether no kernel has been cached yet in this environment (the next import compiles)."""
    root = os.environ.get("NUMBA_CACHE_DIR")
    return root is None or not any(Path(root).rglob("*.nbi"))


def kernel(signature: str):
    """Compile the decorated function for ``signature`` (e.g. ``"f8(in1, f8[::1])"``, see
    ``_NAMES``) in nopython mode, cached; IEEE arithmetic (no fast-math, so NaN checks hold)."""
    sig = eval(signature, {}, _NAMES)  # noqa: S307  (the project's own literal strings)
    return numba.njit(sig, cache=True, nogil=True, error_model="numpy")
