"""Road surface inputs: ISO 8608 random profiles, measured profiles, discrete events, wheel inputs.

Conventions (shared with the rest of ``tow_env``):
  * distance ``x`` in metres from the start of the profile, heights in metres, positive up;
  * a profile is sampled on a uniform grid ``x_k = k * dx`` (last axis of the array);
  * spatial frequency ``n`` in cycle/m, one-sided PSDs.
All bad input raises ``ValueError`` whose message names the offending argument.

The one road pipeline of the package (``simulate`` and the env both build their roads here,
from the ISO 8608 synthesis through events and measured profiles to an episode's faded road),
and the batched synthesis of many episodes' roads at once (on threads, its spectra compiled),
hence its ~750 lines; the phases' generator is ``pcg64.py``'s.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import queue
import threading
from dataclasses import dataclass
from typing import NamedTuple, Sequence, Union

import numpy as np
from numpy.typing import ArrayLike

from . import pcg64, validate
from ._jit import jit_nogil

__all__ = [
    "N0",
    "WAVINESS",
    "N_MIN",
    "N_MAX",
    "ROAD_CLASSES",
    "validate_road_class",
    "iso8608_psd",
    "iso8608_harmonics",
    "iso8608_profile",
    "temporal_psd",
    "profile_variance",
    "load_profile_csv",
    "resample_profile",
    "Bump",
    "Trench",
    "Joint",
    "add_events",
    "wheel_heights",
    "fade_window",
    "SurfaceMemo",
    "episode_profile",
    "episode_profiles",
]

N0: float = 0.1  # ISO 8608 reference spatial frequency, cycle/m
WAVINESS: float = 2.0  # ISO 8608 exponent w of the simplified (straight-line) PSD
N_MIN: float = 0.011  # ISO 8608 band used for synthesis, cycle/m (wavelength ~91 m) ...
N_MAX: float = 2.83  # ... to ~0.35 m
# Geometric-mean G_q(n0) of each class in m^3 (ISO 8608 Table: A = 16e-6, x4 per class; class
# bounds are x2 either side).  Built as exact powers of four so that class B is *bit-exactly*
# 4x class A and the synthesised heights are exactly 2x for the same seed.
ROAD_CLASSES: dict[str, float] = {c: 16e-6 * 4.0**i for i, c in enumerate("ABCDEFGH")}

# Relative slack when comparing grid frequencies to band limits, so that e.g. n_max = 1/(2 dx)
# keeps the Nyquist cell despite rounding in i * dn.
_REL_TOL = 1e-9


def _finite_positive(value: object, name: str, positive: bool = True) -> float:
    """``value`` as a finite float (and > 0 if ``positive``): ``validate.number``."""
    return validate.number(name, value, 0.0 if positive else None, strict=True)


def _array(value: ArrayLike, name: str) -> np.ndarray:
    """``value`` as a float array without NaN or inf: ``validate.finite_array``."""
    return validate.finite_array(name, value)


def validate_road_class(road_class: str) -> str:
    """Return the upper-case ISO 8608:2016 road class letter (A..H); case-insensitive."""
    if isinstance(road_class, str) and road_class.upper() in ROAD_CLASSES:
        return road_class.upper()
    raise ValueError(f"road_class must be one of A..H, got {road_class!r}")


def iso8608_psd(n: ArrayLike, road_class: str) -> np.ndarray:
    """ISO 8608 one-sided displacement PSD ``G_q(n) = G_q(n0) (n/n0)^-w`` in m^3.

    Follows the ISO 8608:2016 simplified PSD with n0 = 0.1 cycle/m, w = 2 and the class
    geometric-mean ``G_q(n0)`` of :data:`ROAD_CLASSES`.  ``n`` (cycle/m) must be > 0 and finite
    (the PSD diverges at n = 0).
    """
    g0 = ROAD_CLASSES[validate_road_class(road_class)]
    n_arr = _array(n, "n")
    if np.any(n_arr <= 0):
        raise ValueError("n must be positive (spatial frequency in cycle/m)")
    return g0 * (n_arr / N0) ** (-WAVINESS)


def _band(n_min: float, n_max: float) -> tuple[float, float]:
    lo, hi = _finite_positive(n_min, "n_min"), _finite_positive(n_max, "n_max")
    if lo >= hi:
        raise ValueError(f"n_min must be < n_max, got n_min={lo}, n_max={hi}")
    return lo, hi


def _synthesis_grid(length: float, dx: float, n_min: float, n_max: float) -> tuple[int, int]:
    """Validate synthesis arguments; return ``(n_points, n_fft)``."""
    length, dx = _finite_positive(length, "length"), _finite_positive(dx, "dx")
    n_min, n_max = _band(n_min, n_max)
    if n_max > 0.5 / dx * (1 + _REL_TOL):
        raise ValueError(f"dx={dx} too coarse: Nyquist 1/(2*dx)={0.5 / dx:.6g} cycle/m is below n_max={n_max}")
    n_points = int(round(length / dx)) + 1
    if n_points < 2:
        raise ValueError(f"length={length} must be at least dx={dx}")
    # Smallest power of two >= n_points: the harmonic sum has period n_fft*dx >= length, so the
    # profile never repeats within its length, and irfft is fast.
    n_fft = 1 << (n_points - 1).bit_length()
    return n_points, n_fft


class _Grid(NamedTuple):
    """A synthesis's harmonic grid (``_harmonic_grid``); the arrays are read-only."""

    n_points: int  # profile samples
    n_fft: int  # the irfft's length, a power of two
    freqs: np.ndarray  # n_i (cycle/m)
    amps: np.ndarray  # A_i (m)
    cells: np.ndarray  # the rfft cell of each n_i
    half: np.ndarray  # A_i / 2: a cell's coefficient is A_i (-1j) e^{i phi} / 2 (``_spectrum_cells``)


def _libm_pow(x: np.ndarray, p: float) -> np.ndarray:
    """``x ** p`` element by element through the C library's ``pow`` (``math.pow``).

    numpy's ``**`` takes other code on other CPUs: on one with AVX-512 (numpy's ``X86_V4``
    dispatch) its vectorised power rounds the last bit of some harmonics otherwise than libm's
    ``pow``, which numpy calls on a CPU without it. Every road's heights then differ in their last
    bits, and the contact-rich tasks' episodes carry them into the leaderboard's printed digits
    (``tests/test_road.py`` synthesises a road with numpy's AVX-512 code on and off). The grid is
    computed once per road setting (``_harmonic_grid`` is cached), so the scalar calls cost
    nothing that counts; they give the bits numpy gives without AVX-512, so no road changed on
    a machine without it.
    """
    return np.fromiter((math.pow(v, p) for v in x.tolist()), dtype=np.float64, count=x.size)


# An entry is 40 B a harmonic: 37 kB for an env's 16384-point road of 0.02 m, 2.4 MB for 20 km.
@functools.lru_cache(maxsize=16)
def _harmonic_grid(road_class: str, length: float, dx: float, n_min: float, n_max: float) -> _Grid:
    """What a synthesis computes before drawing phases (validated arguments), read-only.

    None of it depends on the generator, and an env resets its road with the same class, length
    and ``dx`` every episode: kept, the arange, band mask, power and square root over the grid
    (half of a 16384-point synthesis's time, as much as its ``irfft``) are done once. The arrays
    are those the expressions give, so the profiles are the same bit for bit.
    """
    g0 = ROAD_CLASSES[validate_road_class(road_class)]
    n_points, n_fft = _synthesis_grid(length, dx, n_min, n_max)
    dn = 1.0 / (n_fft * dx)
    i = np.arange(1, n_fft // 2 + 1)  # rfft cells 1..Nyquist (n_min > 0 excludes DC)
    freqs = i * dn
    keep = (freqs >= n_min * (1 - _REL_TOL)) & (freqs <= n_max * (1 + _REL_TOL))
    freqs = freqs[keep]
    amps = np.sqrt(2.0 * g0 * _libm_pow(freqs / N0, -WAVINESS) * dn)
    cells = np.rint(freqs * n_fft * dx).astype(np.int64)
    # irfft(norm="forward"): x_k = X_0 + 2 Re sum X_i e^{2 pi i ik/N} + Re(X_{N/2}) (-1)^k, so an
    # interior cell needs X_i = A (-1j) e^{i phi} / 2, the Nyquist cell A sin(phi) (counted once).
    half = 0.5 * amps
    for a in (freqs, amps, cells, half):
        a.flags.writeable = False
    return _Grid(n_points, n_fft, freqs, amps, cells, half)


def _checked_grid(road_class: str, length: float, dx: float, n_min: float, n_max: float) -> _Grid:
    """``_harmonic_grid`` of the arguments, checked first (its cache takes the checked values)."""
    length, dx = _finite_positive(length, "length"), _finite_positive(dx, "dx")
    n_min, n_max = _band(n_min, n_max)
    return _harmonic_grid(validate_road_class(road_class), length, dx, n_min, n_max)


def _phases(grid: _Grid, rng: np.random.Generator) -> np.ndarray:
    """The phases of ``grid``'s harmonics, drawn from ``rng`` (one call, ascending frequency)."""
    # Only an explicit Generator: no global/legacy random state, so runs are reproducible.
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return rng.uniform(0.0, 2.0 * np.pi, size=grid.freqs.size)


def _harmonics(
    road_class: str, length: float, dx: float, rng: np.random.Generator, n_min: float, n_max: float
) -> tuple[_Grid, np.ndarray]:
    """``_checked_grid`` of the arguments and the phases drawn from ``rng``."""
    grid = _checked_grid(road_class, length, dx, n_min, n_max)
    return grid, _phases(grid, rng)


@jit_nogil
def _spectrum_cells(half, cells, phases, spec):
    """``spec[r, cells[i]] = half[i] (-1j) e^{i phases[r, i]}`` for every row ``r`` (``_Grid``).

    Compiled, and bit for bit what numpy gives for ``(0.5 * amps * (-1j)) * np.exp(1j * phases)``,
    without its temporaries and its complex exp's special cases (the vector reset's time:
    ``docs/performance.md``, ``benchmarks/ab_step.py --resets``): numpy's complex exp is libm's ``cexp``, which for a purely imaginary argument returns ``(cos phi, sin phi)``
    from the ``sincos`` that libm's ``cos`` and ``sin`` are (``tests/test_road.py`` compares them
    on random phases), and the product of ``(0, -A/2)`` with ``(c, s)`` is ``(A/2 s, -(A/2 c))``
    exactly: each of its other terms is a product by zero. It releases the GIL, so that the
    synthesis's threads run it side by side.
    """
    for r in range(phases.shape[0]):
        for i in range(cells.shape[0]):
            phi = phases[r, i]
            spec[r, cells[i]] = complex(half[i] * math.sin(phi), -(half[i] * math.cos(phi)))


def _seeded_phases(grid: _Grid, seeds: Sequence[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """The phases ``_phases(grid, np.random.default_rng([split, seed]))`` of each ``(split,
    seed)``, one row each, and each generator's state after them (``pcg64.pcg64_state`` of a row
    gives the dict): ``pcg64.seeded_uniform``, compiled, in one call."""
    return pcg64.seeded_uniform(seeds, grid.freqs.size, 2.0 * np.pi)


# Rows per irfft of a batch synthesis: 16 rows of a 16384-point road are 2 MB of spectrum and 2 MB
# of heights, which stay in the cache between the spectrum's writes and the transform's reads;
# a block's call costs about two thirds of its rows' calls one by one (73 against 103-112 us a row).
_SYNTHESIS_ROWS = 16


def _synthesis_block(grid: _Grid, phases: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The harmonic sums of ``grid`` with each row of ``phases``: (len(phases), n_points) heights,
    written into ``out`` if given (an array of that shape: the transform writes there directly
    when ``n_points`` is the transform's length, else its result is copied).

    One inverse real FFT for the block. numpy's irfft transforms each row of a batch as it
    transforms a single row, so a row is bit for bit the profile of its phases alone
    (``tests/test_road.py``). numpy releases the GIL in its loops, so blocks run in threads.
    """
    top = grid.n_fft // 2
    spec = np.zeros((phases.shape[0], top + 1), dtype=complex)
    _spectrum_cells(grid.half, grid.cells, phases, spec)  # the cells' coefficients: _harmonic_grid
    if grid.cells.size and grid.cells[-1] == top:
        spec[:, -1] = grid.amps[-1] * np.sin(phases[:, -1])
    if out is not None and grid.n_points == grid.n_fft:
        return np.fft.irfft(spec, n=grid.n_fft, norm="forward", axis=-1, out=out)
    heights = np.fft.irfft(spec, n=grid.n_fft, norm="forward", axis=-1)[:, : grid.n_points]
    if out is None:
        return heights
    out[...] = heights
    return out


class _Synthesis:
    """The random surfaces of a batch, synthesised in blocks of ``_SYNTHESIS_ROWS`` rows while the
    caller draws the next blocks' phases and the roads' random events: a block is queued as soon
    as its rows are drawn, for ``threads - 1`` threads started here; leaving the ``with``, the
    caller's thread takes the blocks still queued too, waits for the others and raises what a
    block raised. One thread: each block at once, in the caller's thread.

    ``threads - 1``, not ``threads``: the caller's thread is the last worker, and one more thread
    would contend with the caller's Python for the cores and the GIL (a variant with ``threads``
    workers was slower: ``docs/performance.md``, ``benchmarks/ab_step.py --resets``).

    Each block is ``_synthesis_block`` of its phases, written to the next rows of a
    :class:`SurfaceMemo` if one has room (the memo keeps them), else to a fresh block, and then
    copied into its rows of the caller's ``out`` by the same thread (numpy releases the GIL in
    the copy as in the transform). A memo's rows, not fresh blocks: a 1024-road batch's 134 MB
    of fresh memory took longer to touch than to compute (first writes to a page cost ~5 us on
    the 2-core machine, the synthesis of its 512 heights ~2 us), and so do fresh blocks of a
    small batch, whose freed memory the allocator hands back to the system.
    """

    def __init__(self, out: np.ndarray, surfaces: SurfaceMemo | None, threads: int) -> None:
        self.out, self.surfaces = out, surfaces
        self.queue: queue.SimpleQueue = queue.SimpleQueue()
        self.errors: list[BaseException] = []
        self.unkept: list[tuple[tuple, np.ndarray, int]] = []  # a full memo's surfaces, put after the blocks
        self.workers = [threading.Thread(target=self._work, daemon=True) for _ in range(threads - 1)]
        for worker in self.workers:
            worker.start()

    def __enter__(self) -> "_Synthesis":
        return self

    def add(self, grid: _Grid, keys: list[tuple], states: np.ndarray, rows: list[int], phases: np.ndarray) -> None:
        """A block: the surfaces of ``phases`` (one row each, at most ``_SYNTHESIS_ROWS``, as
        ``_seeded_phases`` returns them) on ``grid``, for rows ``rows`` of ``out`` (``keys`` and the
        generators' PCG64 ``states`` after the phases, for the memo); queued, or (one thread)
        synthesised at once."""
        kept = None if self.surfaces is None else self.surfaces.free_rows(len(keys))
        for key, state, row in zip(keys, states, rows):
            if kept is not None:
                self.surfaces.put(key, state)  # its surface: the next row of free_rows, written below
            elif self.surfaces is not None:
                self.unkept.append((key, state, row))
        job = (grid, phases, kept, rows)
        if self.workers:
            self.queue.put(job)
        else:
            self._run(*job)

    def _run(self, grid: _Grid, phases: np.ndarray, kept: np.ndarray | None, rows: list[int]) -> None:
        heights = _synthesis_block(grid, phases, kept)
        if rows == list(range(rows[0], rows[0] + len(rows))):
            self.out[rows[0] : rows[-1] + 1] = heights  # one copy (and one GIL hand-over), not a row's each
        else:
            for row, h in zip(rows, heights):
                self.out[row] = h

    def _work(self) -> None:
        """A worker: the queued blocks until a None; an error is kept for the caller, and the
        blocks after it are still taken (so that the caller's wait ends)."""
        while (job := self.queue.get()) is not None:
            try:
                self._run(*job)
            except BaseException as exc:  # noqa: BLE001  (raised again by the caller, in __exit__)
                self.errors.append(exc)

    def __exit__(self, kind, *_) -> None:
        helping = kind is None and bool(self.workers)  # the caller's thread takes blocks too
        for _ in range(len(self.workers) + helping):
            self.queue.put(None)  # one for each thread: each takes blocks until its first None
        if helping:
            self._work()
        for worker in self.workers:
            worker.join()
        if kind is None and self.errors:
            raise self.errors[0]
        if kind is None:
            for key, state, row in self.unkept:  # a full memo keeps what room it has left
                self.surfaces.put(key, state, self.out[row])


def iso8608_harmonics(
    road_class: str, length: float, dx: float, rng: np.random.Generator, *, n_min: float = N_MIN, n_max: float = N_MAX
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Harmonics ``(n_i, A_i, phi_i)`` used by :func:`iso8608_profile` (same arguments).

    Harmonic superposition (Shinozuka & Jan 1972, J. Sound Vib. 25(1):111-128):
    ``A_i = sqrt(2 G_q(n_i) dn)`` with ``n_i = i dn``, ``dn = 1/(N_fft dx)``, kept where
    ``n_min <= n_i <= n_max``.  The factor 2 makes each sinusoid's variance ``A_i^2/2`` equal
    ``G_q(n_i) dn``, so the one-sided PSD is reproduced (dropping it halves the PSD).
    Phases: one ``rng.uniform(0, 2*pi, size=len(n_i))`` call in ascending frequency order.
    """
    grid, phases = _harmonics(road_class, length, dx, rng, n_min, n_max)
    return grid.freqs.copy(), grid.amps.copy(), phases


def iso8608_profile(
    road_class: str, length: float, dx: float, rng: np.random.Generator, *, n_min: float = N_MIN, n_max: float = N_MAX
) -> np.ndarray:
    """Random road heights (m) at ``x_k = k dx``, ``k = 0..round(length/dx)``, ISO 8608 class.

    ``q(x) = sum_i A_i sin(2 pi n_i x + phi_i)`` with the harmonics of
    :func:`iso8608_harmonics` (Shinozuka & Jan 1972).  Because every ``n_i`` lies on the rFFT
    grid of ``N_fft`` points, the sum is evaluated *exactly* by one inverse real FFT:
    ``sin(theta + phi) = Re(-1j e^{i phi} e^{i theta})``.  Requires ``n_max <= 1/(2 dx)``.
    """
    grid, phases = _harmonics(road_class, length, dx, rng, n_min, n_max)
    return _synthesis_block(grid, phases[None])[0]


def temporal_psd(f: ArrayLike, road_class: str, speed: float) -> np.ndarray:
    """Temporal PSD (m^2/Hz) seen by a wheel at constant ``speed`` v (m/s): ``G_q(f/v) / v``.

    From ``n = f/v`` and conservation of variance, ``G(f) df = G_q(n) dn`` (ISO 8608:2016;
    Wong, Theory of Ground Vehicles, ride chapter).  ``f`` in Hz, > 0.
    """
    v = _finite_positive(speed, "speed")
    f_arr = _array(f, "f")
    if np.any(f_arr <= 0):
        raise ValueError("f must be positive (temporal frequency in Hz)")
    return iso8608_psd(f_arr / v, road_class) / v


def profile_variance(road_class: str, n_min: float = N_MIN, n_max: float = N_MAX) -> float:
    """Analytic height variance (m^2): ``int_{n_min}^{n_max} G_q(n) dn`` (ISO 8608 PSD).

    General w != 1: ``G_q(n0) n0^w (n_max^(1-w) - n_min^(1-w)) / (1-w)``; for w = 2 this is
    ``G_q(n0) n0^2 (1/n_min - 1/n_max)``.
    """
    g0 = ROAD_CLASSES[validate_road_class(road_class)]
    n_min, n_max = _band(n_min, n_max)
    w = WAVINESS
    return g0 * N0**w * (n_max ** (1 - w) - n_min ** (1 - w)) / (1 - w)


def load_profile_csv(path: Union[str, os.PathLike[str]]) -> tuple[np.ndarray, np.ndarray]:
    """Read a measured profile: comma-separated ``distance_m,height_m`` rows, optional header.

    The first line is treated as a header if it is not numeric.  Blank lines are ignored.
    Returns ``(x, q)``; raises ValueError naming the file and the problem (missing file,
    < 2 rows, wrong column count, non-numeric/non-finite value, x not strictly increasing).
    """
    where = repr(os.fspath(path))
    try:
        with open(path, encoding="utf-8") as fh:
            lines = fh.read().splitlines()
    except OSError as exc:
        raise ValueError(f"path {where}: cannot read file ({exc.strerror})") from None
    rows: list[tuple[float, float]] = []
    for lineno, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        fields = [s.strip() for s in line.split(",")]
        try:
            values = [float(s) for s in fields]
        except ValueError:
            if lineno == 1:  # the (only) header line allowed
                continue
            raise ValueError(f"{where} line {lineno}: non-numeric value in {line!r}") from None
        if len(values) != 2:
            raise ValueError(f"{where} line {lineno}: expected 2 columns, got {len(values)}")
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"{where} line {lineno}: non-finite value in {line!r}")
        rows.append((values[0], values[1]))
    if len(rows) < 2:
        raise ValueError(f"{where}: need at least 2 data rows, got {len(rows)}")
    data = np.array(rows)
    if np.any(np.diff(data[:, 0]) <= 0):
        raise ValueError(f"{where}: distance column is not strictly increasing")
    return data[:, 0].copy(), data[:, 1].copy()


def resample_profile(x: ArrayLike, q: ArrayLike, dx: float) -> np.ndarray:
    """Linearly interpolate ``q(x)`` onto ``x[0] + k dx`` for ``k = 0..floor((x[-1]-x[0])/dx)``.

    Index 0 of the result corresponds to ``x[0]`` (positions are re-referenced to the first
    sample).  Piecewise-linear interpolation (numpy.interp).
    """
    dx = _finite_positive(dx, "dx")
    x_arr, q_arr = _array(x, "x"), _array(q, "q")
    if x_arr.ndim != 1 or x_arr.shape != q_arr.shape or x_arr.size < 2:
        raise ValueError(f"x and q must be 1-D with the same shape (>= 2 points), got {x_arr.shape} and {q_arr.shape}")
    if np.any(np.diff(x_arr) <= 0):
        raise ValueError("x must be strictly increasing")
    # Tiny slack so that a span that is a whole number of dx keeps its last point.
    n = int(math.floor((x_arr[-1] - x_arr[0]) / dx * (1 + _REL_TOL))) + 1
    grid = np.minimum(x_arr[0] + np.arange(n) * dx, x_arr[-1])
    return np.interp(grid, x_arr, q_arr)


def _check_event(position: float, **positive: float) -> None:
    """Event fields: finite position (may be off the profile), positive finite sizes."""
    _finite_positive(position, "position", positive=False)
    for name, value in positive.items():
        _finite_positive(value, name)


def _raised_cosine(x: ArrayLike, position: float, length: float) -> np.ndarray:
    """Unit ``(1 - cos(2 pi (x - x0)/L)) / 2`` on ``|x - position| <= L/2``, zero elsewhere."""
    x_arr = _array(x, "x")
    s = x_arr - (position - 0.5 * length)
    inside = (s >= 0) & (s <= length)
    return np.where(inside, 0.5 * (1.0 - np.cos(2.0 * np.pi * s / length)), 0.0)


@dataclass(frozen=True)
class Bump:
    """Raised-cosine bump: base ``length`` (m) centred at ``position`` (m), peak ``height`` > 0."""

    position: float
    length: float
    height: float

    def __post_init__(self) -> None:
        _check_event(self.position, length=self.length, height=self.height)

    def height_at(self, x: ArrayLike) -> np.ndarray:
        """``height (1 - cos(2 pi s / length)) / 2``, s measured from the bump's leading edge."""
        return self.height * _raised_cosine(x, self.position, self.length)


@dataclass(frozen=True)
class Trench:
    """Raised-cosine dip: base ``length`` (m) centred at ``position`` (m), bottom -``depth``."""

    position: float
    length: float
    depth: float

    def __post_init__(self) -> None:
        _check_event(self.position, length=self.length, depth=self.depth)

    def height_at(self, x: ArrayLike) -> np.ndarray:
        """``-depth (1 - cos(2 pi s / length)) / 2`` (mirror image of :class:`Bump`)."""
        return -self.depth * _raised_cosine(x, self.position, self.length)


@dataclass(frozen=True)
class Joint:
    """Expansion joint / gap: rectangular dip of ``depth`` over ``width`` centred at ``position``.

    This is the raw surface.  A tyre of finite radius bridges a narrow gap; apply a tyre
    envelope (e.g. in the tyre model) if that matters -- it is not done here.
    """

    position: float
    width: float
    depth: float

    def __post_init__(self) -> None:
        _check_event(self.position, width=self.width, depth=self.depth)

    def height_at(self, x: ArrayLike) -> np.ndarray:
        """``-depth`` on the half-open ``[position - width/2, position + width/2)``, else 0."""
        x_arr = _array(x, "x")
        # Half-open so abutting joints never double-count a grid point.
        inside = (x_arr >= self.position - 0.5 * self.width) & (x_arr < self.position + 0.5 * self.width)
        return np.where(inside, -self.depth, 0.0)


def add_events(profile: ArrayLike, dx: float, events: Sequence[Union[Bump, Trench, Joint]]) -> np.ndarray:
    """Return ``profile + sum(e.height_at(x_k))`` with ``x_k = k dx`` along the last axis.

    Events superpose linearly on the surface; the input array is not modified.
    """
    dx = _finite_positive(dx, "dx")
    prof = _array(profile, "profile")
    if prof.ndim < 1 or prof.shape[-1] < 1:
        raise ValueError("profile must have at least one point along its last axis")
    out = prof.copy()
    x = np.arange(prof.shape[-1]) * dx
    for k, event in enumerate(events):
        if not isinstance(event, (Bump, Trench, Joint)):
            raise ValueError(f"events[{k}] must be a Bump, Trench or Joint, got {type(event).__name__}")
        out = out + event.height_at(x)
    return out


def wheel_heights(profile: ArrayLike, dx: float, front_position: ArrayLike, offsets: Sequence[float]) -> np.ndarray:
    """Road height under each wheel: ``q(front_position - offsets[j])``, linear interpolation.

    ``offsets[j] >= 0`` is how far wheel j is behind the most forward wheel.  At constant speed
    v, wheel j therefore sees the front wheel's input delayed by ``offsets[j] / v`` seconds
    (the wheelbase time-delay input of ride analysis, e.g. Wong, Theory of Ground Vehicles).
    ``profile`` is (n_points,) with any-shape ``front_position``, or (batch, n_points) with
    ``front_position`` of shape (batch, ...) (one road per batch member).  Returns
    ``front_position.shape + (len(offsets),)``.  Positions must lie in [0, (n_points-1) dx].
    """
    dx = _finite_positive(dx, "dx")
    prof = _array(profile, "profile")
    fp = _array(front_position, "front_position")
    off = _array(offsets, "offsets")
    if off.ndim != 1 or off.size == 0 or np.any(off < 0):
        raise ValueError("offsets must be a non-empty 1-D sequence of values >= 0")
    if prof.ndim not in (1, 2) or prof.shape[-1] < 2:
        raise ValueError(f"profile must be (n_points,) or (batch, n_points), n_points >= 2, got shape {prof.shape}")
    if prof.ndim == 2 and (fp.ndim < 1 or fp.shape[0] != prof.shape[0]):
        raise ValueError(
            f"front_position must have shape (batch, ...) with batch={prof.shape[0]} for a 2-D profile, got {fp.shape}"
        )
    n_points = prof.shape[-1]
    x_end = (n_points - 1) * dx
    pos = fp[..., None] - off  # (..., n_wheels)
    if np.any(pos < 0) or np.any(pos > x_end):
        raise ValueError(f"front_position - offsets must lie within [0, {x_end}] m (got {pos.min()} .. {pos.max()})")
    u = pos / dx
    # Clip so the last grid point interpolates from the final cell (frac = 1).
    i0 = np.clip(np.floor(u).astype(np.intp), 0, n_points - 2)
    frac = np.clip(u - i0, 0.0, 1.0)
    if prof.ndim == 1:
        lo, hi = prof[i0], prof[i0 + 1]
    else:
        # Broadcast a batch index over all trailing axes: one road per batch member.
        b = np.arange(prof.shape[0]).reshape((-1,) + (1,) * (pos.ndim - 1))
        lo, hi = prof[b, i0], prof[b, i0 + 1]
    return lo + frac * (hi - lo)


# --------------------------------------------------------------------- episodes and the fade-in
RANDOM_EVENT_SIZES = {
    "bump": ((0.3, 1.0), (0.01, 0.03)),  # base length (m), height (m)
    "trench": ((0.5, 2.0), (0.01, 0.03)),  # base length (m), depth (m)
    "joint": ((0.02, 0.06), (0.005, 0.015)),  # width (m), depth (m)
}
"""Sizes of random road events (our choice: modest, so that a passive run survives them on class A)."""
RANDOM_EVENT_WINDOW = (2.0, 18.0)
"""s: random events lie where the front axle is at these times (at the cruise speed)."""


def fade_window(t: np.ndarray, fade_in: float) -> np.ndarray:
    """Raised-cosine ramp from 0 to 1 over ``fade_in`` (1 everywhere if ``fade_in`` = 0).

    ``simulate`` fades the wheel inputs over time (s); the env fades the surface over distance
    (m) from the front axle's start (its compiled lookup evaluates the same ramp as
    ``sin(pi u / 2)^2`` by a series, within 4 ulp of 1 of this one: ``envs/step.fade_weight``),
    so its preview sees what the wheels will feel.
    """
    if fade_in <= 0.0:
        return np.ones_like(t)
    return np.where(t < fade_in, 0.5 * (1.0 - np.cos(np.pi * np.clip(t / fade_in, 0.0, 1.0))), 1.0)


class SurfaceMemo:
    """The random surfaces :func:`episode_profiles` made, for later episodes on the same road.

    An episode whose class, split, seed, ``dx`` and ``points`` match one here copies its surface
    instead of synthesising it again (a batch resetting one road at several speeds, as an
    evaluation does), with the state its generator had after the phases, so that its random
    events are drawn as they would be: the same road, bit for bit. At most ``capacity`` surfaces of
    ``points`` samples, in one array allocated at the first and reused after :meth:`clear`: a
    1024-env reset that kept its surfaces in fresh arrays spent longer in the first writes to
    their pages than in the synthesis (about 160 against 60-70 us a road, scratch timings;
    ``benchmarks/bench_env.py`` prints the vector reset's time).
    """

    def __init__(self, capacity: int, points: int) -> None:
        self.capacity = validate.integer("capacity", capacity, 1)
        self.points = validate.integer("points", points, 2)
        # key -> (row of the store, the generator's PCG64 state: a row of _seeded_phases' states)
        self.entries: dict[tuple, tuple[int, np.ndarray]] = {}
        self._heights: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.entries)

    def clear(self) -> None:
        """Forget every surface (the array stays, for the next ones)."""
        self.entries.clear()

    def get(self, key: tuple) -> tuple[np.ndarray, dict] | None:
        """``(heights, generator state)`` of ``key``'s surface (heights read-only), or None."""
        entry = self.entries.get(key)
        if entry is None:
            return None
        heights = self._heights[entry[0]]
        heights.flags.writeable = False
        return heights, entry[1]

    def free_rows(self, m: int) -> np.ndarray | None:
        """A writable (m, points) view of the next ``m`` rows of the store (None if fewer are
        free): the surfaces written there are kept by the next ``m`` calls of ``put`` without
        ``heights``, in order."""
        if len(self.entries) + m > self.capacity:
            return None
        if self._heights is None:
            self._heights = np.empty((self.capacity, self.points))
        return self._heights[len(self.entries) : len(self.entries) + m]

    def put(self, key: tuple, state: dict, heights: np.ndarray | None = None) -> None:
        """Keep ``key``'s surface with its generator ``state``: a copy of ``heights``, or (None)
        the surface already written to the next row of ``free_rows``. A full memo keeps nothing."""
        row = len(self.entries)
        if key in self.entries or row == self.capacity:
            if heights is None:
                raise ValueError(f"put: {key!r} was not written to a free row (it is kept, or the memo is full)")
            return
        if heights is not None:
            self.free_rows(1)[0] = heights
        self.entries[key] = (row, state)


def episode_profile(
    road_class: str,
    split: int,
    seed: int,
    dx: float,
    points: int,
    start: float,
    speed_kmh: float,
    events: Sequence[Union[Bump, Trench, Joint]] = (),
    random_events: int = 0,
    measured: Sequence[float] | None = None,
    surfaces: SurfaceMemo | None = None,
) -> np.ndarray:
    """One period (``points`` samples at ``dx``) of an env episode's road, events added.

    ``measured``: heights (m) to use instead of the random ISO 8608 surface (its length is then
    ``points``); the random events are still drawn from the episode's stream.

    The generator is ``default_rng([split, seed])`` (the env's three splits are disjoint streams
    whatever the seed). It draws the ISO 8608 phases, then the random events (positions ahead of
    the front axle's start ``start``, where it is at ``RANDOM_EVENT_WINDOW`` s of ``speed_kmh``).
    Exactly one period of the harmonic sum (``points`` is a power of two), so the road continues
    seamlessly past its end: an episode of any length never runs out of road.

    ``surfaces``: a :class:`SurfaceMemo` that keeps each random surface made through it, for a
    later call on the same road (copied, not synthesised again: the same road bit for bit).
    :func:`episode_profiles` makes the roads of many episodes at once.
    """
    road = (road_class, split, seed, speed_kmh, events, random_events)
    return episode_profiles([road], dx, points, start, measured, surfaces)[0]


def episode_profiles(
    roads: Sequence[tuple],
    dx: float,
    points: int,
    start: float,
    measured: Sequence[float] | None = None,
    surfaces: SurfaceMemo | None = None,
    out: np.ndarray | None = None,
    rows: Sequence[int] | None = None,
    threads: int = 1,
) -> np.ndarray:
    """:func:`episode_profile` of each of ``roads``, one ``(road_class, split, seed, speed_kmh,
    events, random_events)`` per episode (the other arguments are every episode's), bit for bit:
    episode j's road is row j of the (len(roads), points) result, or row ``rows[j]`` of ``out``
    (written and returned). The random surfaces are synthesised in blocks, on up to ``threads``
    threads while the next roads are drawn (``_Synthesis``); an episode whose surface another
    made, in this call or in ``surfaces``, copies it.
    """
    if out is None:
        out = np.empty((len(roads), points))
    rows = range(len(roads)) if rows is None else rows
    if out.ndim != 2 or out.shape[1] != points or len(rows) != len(roads):
        raise ValueError(f"out must have {points} columns and rows one per road, got {out.shape} and {len(rows)} rows")
    if surfaces is not None and surfaces.points != points:
        raise ValueError(f"surfaces holds roads of {surfaces.points} points, not {points}")
    surface = None if measured is None else np.array(measured, dtype=float)
    made: dict[str, list] = {}  # road class -> [(key, row, split, seed)] of the surfaces to make, in order
    new_keys: set[tuple] = set()
    for (road_class, split, seed, *_), row in zip(roads, rows):
        key = (road_class, split, seed, dx, points)
        if surface is None and key not in new_keys and (surfaces is None or surfaces.get(key) is None):
            new_keys.add(key)
            made.setdefault(road_class, []).append((key, row, split, seed))
    first: dict[tuple, tuple] = {}  # the surfaces this call makes: key -> (row of out, generator state)
    generator = None  # one Generator for the random events, set to each road's state in turn
    keys, placed_rows = [], []
    with _Synthesis(out, surfaces, threads) as synthesis:
        for road_class, new in made.items():  # a block's phases at once, then its synthesis
            grid = _checked_grid(road_class, (points - 1) * dx, dx, N_MIN, N_MAX)
            for a in range(0, len(new), _SYNTHESIS_ROWS):
                block = new[a : a + _SYNTHESIS_ROWS]
                phases, states = _seeded_phases(grid, [(split, seed) for *_, split, seed in block])
                keys_b, rows_b = [key for key, *_ in block], [row for _, row, *_ in block]
                for key, row, state in zip(keys_b, rows_b, states):
                    first[key] = (row, state)
                synthesis.add(grid, keys_b, states, rows_b, phases)
        for road_class, split, seed, speed_kmh, events, random_events in roads:
            key = (road_class, split, seed, dx, points)
            placed = list(events)
            if random_events:  # drawn from the road's generator after its phases
                if surface is not None:  # a measured road: the generator draws the random events only
                    rng = np.random.default_rng([split, seed])
                else:
                    generator = generator or np.random.Generator(np.random.PCG64(0))
                    generator.bit_generator.state = pcg64.pcg64_state((first.get(key) or surfaces.get(key))[1])
                    rng = generator
                v = speed_kmh / 3.6
                for _ in range(random_events):
                    kind = ("bump", "trench", "joint")[int(rng.integers(3))]
                    (l_lo, l_hi), (h_lo, h_hi) = RANDOM_EVENT_SIZES[kind]
                    pos = v * rng.uniform(*RANDOM_EVENT_WINDOW)
                    size, height = rng.uniform(l_lo, l_hi), rng.uniform(h_lo, h_hi)
                    placed.append({"bump": Bump, "trench": Trench, "joint": Joint}[kind](pos, size, height))
            keys.append(key)
            placed_rows.append(placed)
    for key, row in zip(keys, rows):  # the other rows copy a surface; the events come after
        if surface is not None:
            out[row] = surface
        elif key not in first:
            out[row] = surfaces.get(key)[0]
        elif first[key][0] != row:
            out[row] = out[first[key][0]]
    for row, placed in zip(rows, placed_rows):
        if placed:
            shifted = [dataclasses.replace(e, position=e.position + start) for e in placed]
            out[row] = add_events(out[row], dx, shifted)
    return out
