"""numba for the one compiled copy of the physics: the decorator, ``prange``, records, thread counts.

Every compiled function of the package is decorated with ``jit`` (``numba.njit(cache=True)``)
or a variant of it (``jit_ieee``, ``jit_inline``, ``jit_nogil``, ``jit_parallel``): compiled once per machine
and cached on disk, in the package's ``__pycache__`` folders, or in numba's user cache when those
are read-only (numba's own fallback).
``NUMBA_DISABLE_JIT=1`` runs the very same source as plain Python (slow, but one copy: a test
checks that it gives the compiled trajectory).

numba checks a cached function against its own source file only. ``envs/step.py`` compiles
``dynamics.py``'s functions into its kernels, so an edit to ``dynamics.py`` alone would leave a
stale ``step.py`` cache behind; ``_drop_stale_caches`` removes the package's caches when any
compiled source changed since they were written.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np

try:
    import numba
except ImportError as exc:  # pragma: no cover - depends on the platform
    if os.environ.get("NUMBA_DISABLE_JIT") != "1":
        raise ImportError(
            "tow_env compiles its physics with numba, which could not be imported on this platform "
            f"({exc}); install it (pip install numba), or set NUMBA_DISABLE_JIT=1 to run the same code as plain Python (slow)"
        ) from exc
    numba = None  # NUMBA_DISABLE_JIT=1 without numba: the same source, as plain Python

DISABLE_JIT = numba is None or bool(numba.config.DISABLE_JIT)
PACKAGE = Path(__file__).resolve().parent
COMPILED_SOURCES = ("_jit.py", "dynamics.py", "envs/step.py")
"""Files that hold compiled functions compiled into one another (relative to the package); their
hash keys the caches. ``road.py``'s and ``pcg64.py``'s kernels call nothing of another file:
numba's own check of each source file keeps their caches right."""


def _drop_stale_caches() -> None:
    """Delete the in-tree numba caches if a compiled source changed since they were written."""
    digest = hashlib.sha256()
    for name in COMPILED_SOURCES:
        try:
            digest.update((PACKAGE / name).read_bytes())
        except OSError:
            return
    stamp = digest.hexdigest()
    marker = PACKAGE / "__pycache__" / "compiled-sources.sha256"
    try:
        if marker.read_text() == stamp:
            return
    except OSError:
        pass
    try:
        for name in COMPILED_SOURCES:
            folder = (PACKAGE / name).parent / "__pycache__"
            stem = Path(name).stem
            for path in folder.glob(f"{stem}.*.nb[ic]"):
                path.unlink()
        marker.parent.mkdir(exist_ok=True)
        marker.write_text(stamp)
    except OSError:  # a read-only install: its sources cannot have changed either
        pass


if not DISABLE_JIT:
    _drop_stale_caches()
    # The kernels take records whose leading fields are those of a smaller record (an env's
    # block starts with its physics state), and numba types that as a subtype, warning each time
    # it compiles one such call that the feature is experimental: pages of text on a user's first
    # run. It is what the engine is built on (tests/test_golden.py, test_engine.py check the
    # results), so that one warning is silenced; numba's other warnings are not.
    import warnings

    warnings.filterwarnings(
        "ignore",
        message=r"Record\(.*\) has been considered a subtype of Record\(",
        category=numba.NumbaExperimentalFeatureWarning,
    )

prange = range if numba is None else numba.prange


def jit(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``numba.njit(cache=True)``: compiled on first call, cached on disk."""
    return fn if numba is None else numba.njit(cache=True)(fn)


def jit_ieee(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``jit`` with numba's ``error_model="numpy"``: a division by zero gives IEEE's inf or NaN.

    numba's default model checks every float division for a zero divisor and raises
    ``ZeroDivisionError``: a branch out of every loop that divides, which keeps the loop from
    vectorising (the rods' moves, ``dynamics.rod_power``, stayed scalar for it). Only
    for functions whose divisors are validated or held nonzero (``envs/step.control_step``: the
    physics step, the task's positive scales, counts of at least one); a non-finite state is still
    caught where it arises (``dynamics.accept_step``), and the functions the kernel calls keep the
    default model. The functions it inlines (``jit_inline``) take its model.
    """
    return fn if numba is None else numba.njit(cache=True, error_model="numpy")(fn)


def jit_inline(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``jit`` with ``inline="always"``: numba copies the function into each compiled caller.

    For the small loops over lanes the kernels call at every physics step (``sum_links``,
    ``add_product``, the rods, the road lookup, ...). A separately compiled function is typed for
    any array it may be given, so its loops keep run-time lengths, strides and overlap checks;
    inside its caller it sees the record fields it was given, whose shapes are part of their type,
    and a one-lane block's loops fold to straight-line code: the single env went from 0.94-0.96 to
    1.20-1.22 of Pendulum-v1's steps/s (``benchmarks/bench_env.py``), with the same arithmetic in
    the same order (the trajectories' bits did not move) and no longer first compile (these
    functions no longer compile once per caller's argument types on their own). ``accelerations``
    and ``observe`` stay called: inlined into their four or five callers, ``accelerations`` made
    the first compile several seconds longer for no measurable gain.
    """
    return fn if numba is None else numba.njit(cache=True, inline="always")(fn)


def jit_nogil(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``numba.njit(cache=True, nogil=True)``: for a kernel that Python threads run side by side
    (``road._spectrum_cells``, ``pcg64.uniform_rows``), so it releases the GIL."""
    return fn if numba is None else numba.njit(cache=True, nogil=True)(fn)


def jit_parallel(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``numba.njit(cache=True, parallel=True)``: for kernels whose outer loop is a ``prange``."""
    return fn if numba is None else numba.njit(cache=True, parallel=True)(fn)


if DISABLE_JIT:

    def float_bits(x: float) -> np.int64:
        """The IEEE 754 bits of the float64 ``x`` as an int64 (a bit cast, no conversion)."""
        return np.array(x, dtype=np.float64).view(np.int64)[()]

    def bits_float(bits: int) -> np.float64:
        """The float64 whose IEEE 754 bits are the int64 ``bits`` (``float_bits``' inverse)."""
        return np.array(bits, dtype=np.int64).view(np.float64)[()]

else:
    from llvmlite import ir as _ir
    from numba.core import types as _types
    from numba.extending import intrinsic as _intrinsic

    # numba has no scalar bit cast; an LLVM ``bitcast`` is one instruction (none in a vector
    # register), so a loop over lanes that uses it still vectorises (``dynamics.rod_power``).
    @_intrinsic
    def float_bits(typingctx: Any, x: Any) -> Any:
        if x != _types.float64:
            return None
        return _types.int64(_types.float64), lambda context, builder, sig, args: builder.bitcast(
            args[0], _ir.IntType(64)
        )

    @_intrinsic
    def bits_float(typingctx: Any, bits: Any) -> Any:
        if bits != _types.int64:
            return None
        return _types.float64(_types.int64), lambda context, builder, sig, args: builder.bitcast(
            args[0], _ir.DoubleType()
        )


def records(array: np.ndarray) -> np.ndarray:
    """A structured array as compiled code takes it: itself, or a ``recarray`` view without the JIT.

    numba reads ``rec.field`` from plain structured arrays; plain Python needs a ``recarray`` for
    the same syntax (numba's dispatch of a recarray is 5x slower, hence not always).
    """
    return array.view(np.recarray) if DISABLE_JIT else array


def default_threads() -> int:
    """numba's thread count (``NUMBA_NUM_THREADS``, by default one per CPU)."""
    return 1 if numba is None else int(numba.config.NUMBA_NUM_THREADS)


def _omp_started() -> bool:
    """Whether numba's threading layer has started, and is GNU OpenMP's (a numba internal, read
    defensively: where it cannot be read, the answer is the safe one, True). Run in a forked
    child before anything else there, so it imports nothing (numba imported the module)."""
    try:
        parallel = sys.modules["numba.np.ufunc.parallel"]
        if not parallel._is_initialized:
            return False
        return numba.threading_layer() == "omp"
    except Exception:  # pragma: no cover - depends on numba's internals
        return True


_PARALLEL_FORBIDDEN = False


def _after_fork_in_child() -> None:
    global _PARALLEL_FORBIDDEN
    _PARALLEL_FORBIDDEN = _PARALLEL_FORBIDDEN or _omp_started()


if not DISABLE_JIT and hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)


def parallel_allowed() -> bool:
    """Whether this process may launch numba's parallel kernels (``prange``): not in a child
    forked from a process whose OpenMP threads had started, where numba terminates the child at
    its first launch ("fork() called from a process already using GNU OpenMP, this is unsafe";
    numba calls that layer unsafe to fork). There the callers run the same blocks on one thread
    (``envs/core``, ``integrate.integrate_fast``): the same bits, slower. A child forked before
    any parallel kernel ran starts threads of its own. Not seen: a process that imported tow_env
    only after it was forked from one that ran OpenMP."""
    return not _PARALLEL_FORBIDDEN


def set_threads(n: int) -> None:
    """Threads of the next parallel kernel launched from this Python thread (numba's thread-local
    setting), ``n`` in ``[1, default_threads()]``.

    numba's ``set_num_threads`` takes two process-wide locks at every call (~1.5-3.4 us on the
    2-core machine, against a 16-env step's ~26 us of compiled work; scratch timings). Once it
    has started numba's threading layer, the C setter it ends with is called directly (0.4 us;
    a numba internal, read defensively: where it is missing, the public function each time).
    """
    if DISABLE_JIT:
        return
    if not (isinstance(n, int) and 1 <= n <= numba.config.NUMBA_NUM_THREADS):
        raise ValueError(f"thread count must be an integer in [1, {numba.config.NUMBA_NUM_THREADS}], got {n!r}")
    if _C_SETTER:
        _C_SETTER[0](n)
        return
    numba.set_num_threads(n)  # checks n and starts the threading layer
    _C_SETTER.append(_c_setter() or numba.set_num_threads)


_C_SETTER: list[Callable[[int], Any]] = []  # set_threads' setter, found at its first call


def _c_setter() -> Callable[[int], Any] | None:
    """numba's C setter of the thread count, once its threading layer has started (None if not found)."""
    try:
        parallel = sys.modules["numba.np.ufunc.parallel"]
        setter = parallel._set_num_threads
        return setter if parallel._is_initialized and callable(setter) else None
    except Exception:  # pragma: no cover - depends on numba's internals
        return None


def compile_error(exc: Exception) -> RuntimeError:
    """A one-line error for a kernel that numba could not compile on this platform."""
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return RuntimeError(
        f"numba could not compile tow_env's physics kernels on this platform ({first}); "
        "set NUMBA_DISABLE_JIT=1 to run the same code as plain Python (slow)"
    )
