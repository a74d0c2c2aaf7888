"""numpy's SeedSequence and PCG64, compiled: the uniform draws of many seeded generators in one call.

Drawing a road's phases through its own ``np.random.default_rng([split, seed])`` costs ~29 us in
Python, and a 1024-env reset draws 1024 roads: a quarter of its time, holding the GIL that the
road synthesis's threads need (``benchmarks/bench_reset.py`` prints both ways).
``uniform_rows`` draws what each of those generators would, bit for bit: NEP 19 keeps the
streams of SeedSequence and PCG64 fixed, and ``tests/test_road.py`` checks every number and
every generator state against numpy's. The road synthesis (``road.episode_profiles``) is its one
user; a road's random events are still drawn by a numpy ``Generator`` set to its state
(``pcg64_state``).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ._jit import jit, jit_nogil

__all__ = ["entropy_words", "pcg64_state", "seeded_uniform"]

_SS_INIT_A, _SS_MULT_A = np.uint64(0x43B0D7E5), np.uint64(0x931E8875)  # SeedSequence's hashmix ...
_SS_INIT_B, _SS_MULT_B = np.uint64(0x8B51F9DD), np.uint64(0x58F38DED)  # ... generate_state ...
_SS_MIX_L, _SS_MIX_R = np.uint64(0xCA01F9DD), np.uint64(0x4973F715)  # ... and mix constants
_PCG_MULT_HI, _PCG_MULT_LO = np.uint64(0x2360ED051FC65DA4), np.uint64(0x4385DF649FCCF645)
_M32, _U0, _U1 = np.uint64(0xFFFFFFFF), np.uint64(0), np.uint64(1)
_U11, _U16, _U32, _U58, _U63 = np.uint64(11), np.uint64(16), np.uint64(32), np.uint64(58), np.uint64(63)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2**-53: numpy's next_double


def entropy_words(*values: int) -> list[int]:
    """The 32-bit words numpy's SeedSequence makes of a sequence of ints >= 0 (each int's words,
    least significant first; 0 is one word); ValueError for another value, as numpy's."""
    words = []
    for v in values:
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ValueError(f"a seed's values (a road's split and seed) must be integers >= 0, got {v!r}")
        v = int(v)
        words.append(v & 0xFFFFFFFF)
        v >>= 32
        while v:
            words.append(v & 0xFFFFFFFF)
            v >>= 32
    return words


@jit
def _hashmix(value, hash_const, mult):
    """SeedSequence's hashmix of ``value`` (32-bit words in uint64): ``(value, new hash_const)``;
    ``mult`` is ``_SS_MULT_A`` for the pool's hashes, ``_SS_MULT_B`` for ``generate_state``'s."""
    value ^= hash_const
    hash_const = (hash_const * mult) & _M32
    value = (value * hash_const) & _M32
    return value ^ (value >> _U16), hash_const


@jit
def _mix(x, y):
    """SeedSequence's mix of two 32-bit words."""
    r = (_SS_MIX_L * x - _SS_MIX_R * y) & _M32
    return r ^ (r >> _U16)


@jit
def _pcg_step(hi, lo, inc_hi, inc_lo):
    """PCG64's 128-bit LCG step ``state * MULT + inc`` (mod 2**128) on 64-bit halves."""
    a0, a1 = lo & _M32, lo >> _U32
    b0, b1 = _PCG_MULT_LO & _M32, _PCG_MULT_LO >> _U32
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> _U32) + (p01 & _M32) + (p10 & _M32)
    high = p11 + (p01 >> _U32) + (p10 >> _U32) + (mid >> _U32)  # the high half of lo * MULT_LO
    low = lo * _PCG_MULT_LO
    high = high + hi * _PCG_MULT_LO + lo * _PCG_MULT_HI
    out_lo = low + inc_lo
    return high + inc_hi + (_U1 if out_lo < low else _U0), out_lo


@jit_nogil
def uniform_rows(entropy, n_words, high, out, states, pool):
    """Row ``j`` of ``out``: ``np.random.default_rng(words).uniform(0.0, high, out.shape[1])``,
    ``words`` the first ``n_words[j]`` of ``entropy[j]`` (``entropy_words``, in uint64); the
    generator's PCG64 state after it into ``states[j]``: state's high and low halves, inc's.
    ``pool``: 12 uint64 of scratch, passed in (an array made here would add numpy's allocation
    to this function's first compile).

    SeedSequence (``numpy/random/bit_generator.pyx``): the entropy hashed into a pool of four
    words, ``generate_state(4, uint64)``; PCG64 (``numpy/random/src/pcg64``) seeded with its
    first two words as the state and the last two as the stream, XSL-RR output, and
    ``next_double`` its top 53 bits times 2**-53; ``uniform`` ``low + (high - low) * that``.
    The helpers are called, not inlined: numba would copy each at every call site, and the
    first compile's time goes with the code's size. ``tests/test_road.py`` checks every number
    against numpy's generator.
    """
    seed = pool[4:]
    for j in range(out.shape[0]):
        hc = _SS_INIT_A
        for i in range(4):
            pool[i], hc = _hashmix(entropy[j, i] if i < n_words[j] else _U0, hc, _SS_MULT_A)
        # every pool word into every other, then each word of entropy beyond the pool's four
        # into every pool word (mix_entropy's two loops in one)
        for i_src in range(max(4, n_words[j])):
            for i_dst in range(4):
                if i_src != i_dst:
                    v, hc = _hashmix(pool[i_src] if i_src < 4 else entropy[j, i_src], hc, _SS_MULT_A)
                    pool[i_dst] = _mix(pool[i_dst], v)
        hb = _SS_INIT_B
        for i in range(8):
            seed[i], hb = _hashmix(pool[i % 4], hb, _SS_MULT_B)
        s_hi, s_lo = seed[0] | (seed[1] << _U32), seed[2] | (seed[3] << _U32)
        q_hi, q_lo = seed[4] | (seed[5] << _U32), seed[6] | (seed[7] << _U32)
        inc_hi, inc_lo = (q_hi << _U1) | (q_lo >> _U63), (q_lo << _U1) | _U1
        # seeding: from state 0 one step (0 * MULT + inc = inc), plus the seed, one more step
        lo = inc_lo + s_lo
        hi = inc_hi + s_hi + (_U1 if lo < s_lo else _U0)
        hi, lo = _pcg_step(hi, lo, inc_hi, inc_lo)
        for k in range(out.shape[1]):
            hi, lo = _pcg_step(hi, lo, inc_hi, inc_lo)
            x, rot = hi ^ lo, hi >> _U58
            x = (x >> rot) | (x << ((np.uint64(64) - rot) & _U63))
            out[j, k] = 0.0 + high * (np.float64(x >> _U11) * _TO_UNIT)
        states[j, 0], states[j, 1], states[j, 2], states[j, 3] = hi, lo, inc_hi, inc_lo


def pcg64_state(state: np.ndarray) -> dict:
    """``bit_generator.state`` of a PCG64 at ``state`` (a row of ``uniform_rows``' states; a
    road surface's memo keeps that row, and a road with random events makes the dict of it)."""
    hi, lo, inc_hi, inc_lo = (int(v) for v in state)
    inner = {"state": (hi << 64) | lo, "inc": (inc_hi << 64) | inc_lo}
    return {"bit_generator": "PCG64", "state": inner, "has_uint32": 0, "uinteger": 0}


def seeded_uniform(seeds: Sequence[tuple[int, ...]], n: int, high: float) -> tuple[np.ndarray, np.ndarray]:
    """``np.random.default_rng(list(s)).uniform(0.0, high, n)`` for each ``s`` of ``seeds`` (ints
    >= 0), one row each, and each generator's PCG64 state after it (``pcg64_state`` of a row
    gives the dict): ``uniform_rows`` in one call."""
    words = [entropy_words(*s) for s in seeds]
    entropy = np.zeros((len(words), max(map(len, words), default=1)), dtype=np.uint64)
    for j, w in enumerate(words):
        entropy[j, : len(w)] = w
    out = np.empty((len(words), n))
    states = np.empty((len(words), 4), dtype=np.uint64)
    with np.errstate(over="ignore"):  # uint64 arithmetic wraps on purpose (NUMBA_DISABLE_JIT: numpy's scalars)
        n_words = np.array([len(w) for w in words], dtype=np.int64)
        uniform_rows(entropy, n_words, high, out, states, np.empty(12, dtype=np.uint64))
    return out, states
