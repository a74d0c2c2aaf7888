"""How fast could the vector env be with a compiled physics kernel? A measurement for a decision.

Run from the repository root (needs numba, which is *not* a dependency of tow_env)::

    pip install -e ".[bench]" && PYTHONPATH=. python benchmarks/compiled_bound.py   # the extra is numba

Issue 3 asks for 5 million env-steps/s from the native vector env at 1024 envs on 2 cores;
the numpy env does about 0.2 million (``benchmarks/bench_env.py``). Issue 2 keeps the physics
in numpy and scipy. This script measures what the physics step alone would cost if it were
compiled, so that the choice between "allow a compiled kernel" and "relax the target" is made
on numbers:

1. ``core``: ``TowingCore.step`` of the env, numpy, at ``--num-envs`` envs: the substeps of
   one control step (actuators, ETD2 step, accelerations, element forces) and the per-step
   summaries that reward and termination need. Road refills are excluded (the timed window
   stays inside one road chunk), so this is the physics only.
2. ``scalar`` and ``simd``: the same computation compiled with numba, for the default
   configuration only (shared parameters, ``"both-ends"``, no domain randomisation): ``scalar``
   is a ``prange`` loop over envs, one env per iteration; ``simd`` keeps the envs on the last
   axis, in blocks of 64, so that the compiler vectorises every product across envs (the faster
   of the two, and the best kernel we could write). Each is checked against ``core`` (the
   states after the window agree to 1e-9 relative) before it is timed, so it measures the same
   arithmetic, not a shortcut. ``simd`` is also timed without the per-substep rod update (two
   sines and two powers per env), which is wrong physics and only bounds what that part costs.
3. ``env``: the whole ``TowSlipOutVectorEnv.step`` (physics + action checks, observation,
   reward, info) in numpy; ``env - core`` is the cost of everything that is not physics.

It prints the rates and the best case for a compiled env: the faster kernel plus the numpy
non-physics part, and the kernel alone (as if everything else were free). Then the single env:
``env.step`` against Pendulum-v1 and against its own physics (``TowingCore.step`` at B = 1).

This file holds a second copy of the substep arithmetic (``model.element_forces``,
``model.accelerations``, ``integrate.etd2_step``, ``Actuators.step``) for this measurement
only; nothing in ``tow_env`` imports it, and the agreement check above fails loudly if the
two copies drift apart.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import gymnasium as gym
import numpy as np

import tow_env  # noqa: F401  (registers TowSlipOut-v0)

try:
    import numba
    from numba import njit, prange
except ImportError:  # pragma: no cover - depends on the machine
    sys.exit('benchmarks/compiled_bound.py needs numba: pip install -e ".[bench]"')

TARGET = 5.0e6  # env-steps/s (issue 3)


@njit(inline="always")
def _set_rods(st, s, d0, kb, cb, f0b, tyre_c, tyre_n, eta):
    """Rod coefficients (elements 3, 4) for actuator state ``st`` (preloads 0:2, angles 2:4): ``set_clamp``."""
    for r in range(2):
        e = 3 + r
        s[e] = np.sin(np.deg2rad(st[2 + r]))
        d0[e] = (st[r] / tyre_c) ** (1.0 / tyre_n)
        kb[e] = tyre_n * st[r] / d0[e]
        cb[e] = eta * kb[e]
        f0b[e] = st[r]


@njit(parallel=True, cache=False)
def _control_step(x, acc, state, setpoint, heights, p, S, h, phi, p0, p1, a_low, G, H, W, inv_mass, weight,
                  b_active, f0, k, c, delta0, tyre_c, tyre_n, eta, gain, max_step, low, high, u_row, active, summary):
    """One control step (S substeps) for every env; writes the step summaries into ``summary`` (B, 7)."""
    B = x.shape[0]
    n_act = state.shape[1]
    n_chunks = numba.get_num_threads()
    for chunk in prange(n_chunks):  # scratch arrays once per thread, not per env (allocation is slow)
        xb = np.empty(12)
        ab = np.empty(6)
        st = np.empty(n_act)
        new_st = np.empty(n_act)
        s = np.ones(8)
        f0b = f0.copy()
        kb = k.copy()
        cb = c.copy()
        d0 = delta0.copy()
        g0 = np.empty(6)
        a = np.empty(12)
        acc_a = np.empty(6)
        f = np.empty(8)
        for b in range(chunk * B // n_chunks, (chunk + 1) * B // n_chunks):
            xb[:] = x[b]
            ab[:] = acc[b]
            st[:] = state[b]
            sq_t = 0.0
            sq_n = 0.0
            n_open = 0.0
            lost = 0.0
            u_max = 0.0
            strut_max = -1e300
            rod_max = -1e300
            fa = 0.0
            _set_rods(st, s, d0, kb, cb, f0b, tyre_c, tyre_n, eta)
            for j in range(S):
                # road under the three wheels at the end of the substep, and the rates (first-order hold)
                r1 = heights[b, p + j + 1]
                rate_j = (heights[b, p + j + 1] - heights[b, p + j]) / h
                rate_n = (heights[b, p + j + 2] - heights[b, p + j + 1]) / h
                for i in range(n_act):
                    mv = min(max(gain[i] * (setpoint[b, i] - st[i]), -max_step[i]), max_step[i])
                    new_st[i] = min(max(st[i] + mv, low[i]), high[i])
                if active:
                    fa = new_st[4]
                # ETD2RK predictor (integrate.etd2_step)
                for i in range(6):
                    t = ab[i]
                    for m in range(12):
                        t -= a_low[i, m] * xb[m]
                    g0[i] = t
                for i in range(12):
                    t = 0.0
                    for m in range(12):
                        t += phi[i, m] * xb[m]
                    for m in range(6):
                        t += p0[i, m] * g0[m]
                    a[i] = t
                for it in range(2):  # 0: corrector at the old rods; 1: end of step at the new ones
                    if it == 1:
                        changed = False
                        for i in range(4):
                            if new_st[i] != st[i]:
                                changed = True
                        if changed:
                            _set_rods(new_st, s, d0, kb, cb, f0b, tyre_c, tyre_n, eta)
                        y = xb
                        rr = rate_n
                    else:
                        y = a
                        rr = rate_j
                    # element forces (model.element_forces) and accelerations (model.accelerations)
                    for e in range(8):
                        d = 0.0
                        dr = 0.0
                        for m in range(6):
                            d += G[e, m] * y[m]
                            dr += G[e, m] * y[6 + m]
                        d *= s[e]
                        dr *= s[e]
                        for w in range(3):
                            d += H[e, w] * r1[w]
                            dr += H[e, w] * rr[w]
                        if 2 <= e <= 4:
                            delta = max(d0[e] + d, 0.0)
                            fe = tyre_c * delta * np.sqrt(delta) + cb[e] * dr if delta > 0.0 else 0.0
                        else:
                            fe = f0b[e] + kb[e] * d + cb[e] * dr
                        if e <= 4 or e == 7:
                            fe = max(fe, 0.0)
                        f[e] = fe
                    for m in range(6):
                        t = 0.0
                        for e in range(8):
                            t += f[e] * s[e] * W[e, m]
                        t += fa * b_active[m]
                        acc_a[m] = (t - weight[m]) * inv_mass[m]
                    if it == 0:
                        # ETD2RK corrector
                        for i in range(6):
                            t = acc_a[i] - g0[i]
                            for m in range(12):
                                t -= a_low[i, m] * a[m]
                            g0[i] = t
                        for i in range(12):
                            t = a[i]
                            for m in range(6):
                                t += p1[i, m] * g0[m]
                            xb[i] = t
                    else:
                        for i in range(6):
                            ab[i] = acc_a[i]
                for i in range(n_act):
                    st[i] = new_st[i]
                # the per-step summaries of TowingCore._summarise
                sq_t += ab[0] * ab[0]
                sq_n += ab[2] * ab[2]
                rod_open = (f[3] <= 0.0, f[4] <= 0.0)
                if f[2] <= 0.0 or rod_open[0] or rod_open[1]:
                    n_open += 1.0
                if f[2] <= 0.0 and rod_open[0] and rod_open[1]:
                    lost = 1.0
                u = 0.0
                for m in range(6):
                    u += u_row[m] * xb[m]
                u_max = max(u_max, abs(u))
                strut_max = max(strut_max, f[5])
                rod_max = max(rod_max, f[3], f[4])
            x[b] = xb
            acc[b] = ab
            state[b] = st
            summary[b, 0] = sq_t / S
            summary[b, 1] = sq_n / S
            summary[b, 2] = n_open / S
            summary[b, 3] = lost
            summary[b, 4] = u_max
            summary[b, 5] = strut_max
            summary[b, 6] = rod_max


BLOCK = 64  # envs per block of the SIMD kernel: its (12, BLOCK) state fits in L1


@njit(inline="always")
def _forces_simd(y, r1, rr, lo, n, s_r, d0_r, c_r, f0_r, G, H, W, f0, k, c, delta0, tyre_c,
                 fa, b_active, weight, inv_mass, d, dr, f, out):
    """``model.accelerations`` for a block: y (12, n) states, r1 (3, B) heights, rr (3, n) rates."""
    for e in range(8):
        for t in range(n):
            d[t] = 0.0
            dr[t] = 0.0
        for m in range(6):
            g = G[e, m]
            if g != 0.0:
                for t in range(n):
                    d[t] += g * y[m, t]
                    dr[t] += g * y[6 + m, t]
        if e == 3 or e == 4:
            for t in range(n):
                d[t] *= s_r[e - 3, t]
                dr[t] *= s_r[e - 3, t]
        for w in range(3):
            hh = H[e, w]
            if hh != 0.0:
                for t in range(n):
                    d[t] += hh * r1[w, lo + t]
                    dr[t] += hh * rr[w, t]
        if e == 2:
            for t in range(n):
                delta = max(delta0[2] + d[t], 0.0)
                f[e, t] = max(tyre_c * delta * np.sqrt(delta) + c[2] * dr[t], 0.0) if delta > 0.0 else 0.0
        elif e == 3 or e == 4:
            for t in range(n):
                delta = max(d0_r[e - 3, t] + d[t], 0.0)
                f[e, t] = max(tyre_c * delta * np.sqrt(delta) + c_r[e - 3, t] * dr[t], 0.0) if delta > 0.0 else 0.0
        elif e == 0 or e == 1 or e == 7:
            for t in range(n):
                f[e, t] = max(f0[e] + k[e] * d[t] + c[e] * dr[t], 0.0)
        else:
            for t in range(n):
                f[e, t] = f0[e] + k[e] * d[t] + c[e] * dr[t]
    for m in range(6):
        for t in range(n):
            out[m, t] = fa[t] * b_active[m] - weight[m]
        for e in range(8):
            wm = W[e, m]
            if wm != 0.0:
                if e == 3 or e == 4:
                    for t in range(n):
                        out[m, t] += f[e, t] * s_r[e - 3, t] * wm
                else:
                    for t in range(n):
                        out[m, t] += f[e, t] * wm
        for t in range(n):
            out[m, t] *= inv_mass[m]


@njit(inline="always")
def _sub_matvec(out, mat, y, n):
    """``out -= mat @ y`` for a block (envs on the last axis), skipping the zeros of ``mat``."""
    for i in range(mat.shape[0]):
        for m in range(mat.shape[1]):
            cm = mat[i, m]
            if cm != 0.0:
                for t in range(n):
                    out[i, t] -= cm * y[m, t]


@njit(inline="always")
def _rods_simd(st, n, s_r, d0_r, k_r, c_r, f0_r, tyre_c, tyre_n, eta):
    """``set_clamp`` for a block: rod coefficients from actuator states st (n_act, n)."""
    for r in range(2):
        for t in range(n):
            s_r[r, t] = np.sin(np.deg2rad(st[2 + r, t]))
            d0_r[r, t] = (st[r, t] / tyre_c) ** (1.0 / tyre_n)
            k_r[r, t] = tyre_n * st[r, t] / d0_r[r, t]
            c_r[r, t] = eta * k_r[r, t]
            f0_r[r, t] = st[r, t]


@njit(parallel=True, cache=False)
def _control_step_simd(X, A, ST, SP, RT, p, S, h, phi, p0, p1, a_low, G, H, W, inv_mass, weight,
                       b_active, f0, k, c, delta0, tyre_c, tyre_n, eta, gain, max_step, low, high, u_row, active, SUM,
                       rod_update=True):
    """``_control_step`` with envs on the last axis (X (12, B), A (6, B), ST/SP (n_act, B), road RT
    (M+2, 3, B), SUM (7, B)), in blocks of BLOCK envs, so the compiler vectorises across envs.

    ``rod_update=False`` keeps the rods where they were at the start of the step (wrong physics:
    only to measure what the per-substep ``set_clamp`` work, two sines and two powers, costs)."""
    B = X.shape[1]
    n_act = ST.shape[0]
    for blk in prange((B + BLOCK - 1) // BLOCK):
        lo = blk * BLOCK
        n = min(BLOCK, B - lo)
        x = X[:, lo : lo + n].copy()
        ab = A[:, lo : lo + n].copy()
        st = ST[:, lo : lo + n].copy()
        new = np.empty((n_act, n))
        g0 = np.empty((6, n))
        a = np.empty((12, n))
        acc_a = np.empty((6, n))
        f = np.empty((8, n))
        d = np.empty(n)
        dr = np.empty(n)
        rate = np.empty((3, n))
        fa = np.zeros(n)
        s_r = np.empty((2, n))
        d0_r = np.empty((2, n))
        k_r = np.empty((2, n))
        c_r = np.empty((2, n))
        f0_r = np.empty((2, n))
        acc_sum = np.zeros((3, n))  # tractor^2, nose^2, open substeps
        lost = np.zeros(n)
        u_max = np.zeros(n)
        strut_max = np.full(n, -1e300)
        rod_max = np.full(n, -1e300)
        _rods_simd(st, n, s_r, d0_r, k_r, c_r, f0_r, tyre_c, tyre_n, eta)
        for j in range(S):
            r1 = RT[p + j + 1]
            for w in range(3):
                for t in range(n):
                    rate[w, t] = (RT[p + j + 1, w, lo + t] - RT[p + j, w, lo + t]) / h
            for i in range(n_act):
                for t in range(n):
                    mv = min(max(gain[i] * (SP[i, lo + t] - st[i, t]), -max_step[i]), max_step[i])
                    new[i, t] = min(max(st[i, t] + mv, low[i]), high[i])
            if active:
                for t in range(n):
                    fa[t] = new[4, t]
            for i in range(6):  # predictor: g0 = acc - a_low x
                for t in range(n):
                    g0[i, t] = ab[i, t]
            _sub_matvec(g0, a_low, x, n)
            for i in range(12):
                for t in range(n):
                    a[i, t] = 0.0
                for m in range(12):
                    cm = phi[i, m]
                    for t in range(n):
                        a[i, t] += cm * x[m, t]
                for m in range(6):
                    cm = p0[i, m]
                    for t in range(n):
                        a[i, t] += cm * g0[m, t]
            _forces_simd(a, r1, rate, lo, n, s_r, d0_r, c_r, f0_r, G, H, W, f0, k, c, delta0, tyre_c,
                         fa, b_active, weight, inv_mass, d, dr, f, acc_a)
            for i in range(6):  # corrector: g(a) - g(x_k) = acc_a - a_low a - g0
                for t in range(n):
                    g0[i, t] = acc_a[i, t] - g0[i, t]
            _sub_matvec(g0, a_low, a, n)
            for i in range(12):
                for t in range(n):
                    x[i, t] = a[i, t]
                for m in range(6):
                    cm = p1[i, m]
                    for t in range(n):
                        x[i, t] += cm * g0[m, t]
            if rod_update:
                _rods_simd(new, n, s_r, d0_r, k_r, c_r, f0_r, tyre_c, tyre_n, eta)
            for w in range(3):
                for t in range(n):
                    rate[w, t] = (RT[p + j + 2, w, lo + t] - RT[p + j + 1, w, lo + t]) / h
            _forces_simd(x, r1, rate, lo, n, s_r, d0_r, c_r, f0_r, G, H, W, f0, k, c, delta0, tyre_c,
                         fa, b_active, weight, inv_mass, d, dr, f, ab)
            for i in range(n_act):
                for t in range(n):
                    st[i, t] = new[i, t]
            for t in range(n):  # the per-step summaries of TowingCore._summarise
                acc_sum[0, t] += ab[0, t] * ab[0, t]
                acc_sum[1, t] += ab[2, t] * ab[2, t]
                plat, r0, r1_ = f[2, t] <= 0.0, f[3, t] <= 0.0, f[4, t] <= 0.0
                if plat or r0 or r1_:
                    acc_sum[2, t] += 1.0
                if plat and r0 and r1_:
                    lost[t] = 1.0
                u = 0.0
                for m in range(6):
                    u += u_row[m] * x[m, t]
                u_max[t] = max(u_max[t], abs(u))
                strut_max[t] = max(strut_max[t], f[5, t])
                rod_max[t] = max(rod_max[t], f[3, t], f[4, t])
        X[:, lo : lo + n] = x
        A[:, lo : lo + n] = ab
        ST[:, lo : lo + n] = st
        for t in range(n):
            SUM[0, lo + t] = acc_sum[0, t] / S
            SUM[1, lo + t] = acc_sum[1, t] / S
            SUM[2, lo + t] = acc_sum[2, t] / S
            SUM[3, lo + t] = lost[t]
            SUM[4, lo + t] = u_max[t]
            SUM[5, lo + t] = strut_max[t]
            SUM[6, lo + t] = rod_max[t]


def kernel_args(core):
    """The shared matrices and coefficients of ``core``'s (single, shared) model."""
    if len(core.groups) != 1 or core._shared is None:
        raise SystemExit("the kernel covers the shared-parameter fast path only (no domain randomisation)")
    g = core.groups[0]
    m, d, act = g.model, g.disc, core.actuators
    if core.n_dof != 6:
        raise SystemExit("the kernel covers the six-DOF model only (no cradle)")
    if set(m.constraint) != {"both-ends"}:
        raise SystemExit("the kernel covers constraint='both-ends' only")
    eta = m.params.nose_tyre_damping / m.params.nose_tyre_stiffness
    return (d.phi, d.p0, d.p1, d.a_low, m.G, m.H, m.W, m.inv_mass, m.weight, m.b_active,
            m.f0[0].copy(), m.k[0].copy(), m.c[0].copy(), m.delta0[0].copy(), m.tyre_c, m.tyre_n, eta,
            act.gain, act.max_step, act.low, act.high, core.u_row, core.active)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--num-envs", type=int, default=1024, help="envs (default 1024)")
    ap.add_argument("--steps", type=int, default=200, help="control steps per timed window, inside one road chunk (default 200)")
    ap.add_argument("--repeats", type=int, default=5, help="timed windows; medians are reported (default 5)")
    ap.add_argument("--action-set", default="clamp", choices=("clamp", "active"), help="action set (default clamp)")
    args = ap.parse_args(argv)
    for name in ("num_envs", "steps", "repeats"):
        if getattr(args, name) < 1:  # before any env is built or kernel compiled
            ap.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")

    venv = gym.make_vec("tow_env:TowSlipOut-v0", num_envs=args.num_envs, action_set=args.action_set)
    env = venv.unwrapped
    core = env.core
    if args.steps * core.S + 5 * core.S > core.M:
        ap.error(f"--steps must keep the window inside one road chunk ({core.M // core.S - 5} steps)")
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 1.0, size=(args.steps,) + venv.action_space.shape).astype(np.float32)
    for k in range(5):
        venv.step(actions[k])
    snap = {name: getattr(core, name).copy() for name in ("x", "acc", "state", "n_sub", "sum_sq", "n_samples")}
    p_snap = core.p
    setpoints = [core.actuators.setpoint(env.interface.check_action(a, core.batch)) for a in actions]
    shared = kernel_args(core)

    def restore():
        for name, value in snap.items():
            getattr(core, name)[...] = value
        core.p = p_snap
        core._build_groups(np.arange(0))  # rods back to the snapshot's actuator state

    def run_core():
        for sp in setpoints:
            core.step(sp)

    summary = np.zeros((core.batch, 7))

    def run_scalar(x, acc, state):
        p = p_snap
        for sp in setpoints:
            _control_step(x, acc, state, sp, core.heights, p, core.S, core.h, *shared, summary)
            p += core.S

    road_t = np.ascontiguousarray(core.heights.transpose(1, 2, 0))  # (M+2, 3, B): envs last
    setpoints_t = [np.ascontiguousarray(sp.T) for sp in setpoints]
    summary_t = np.zeros((7, core.batch))

    def run_simd(x, acc, state, rod_update=True):  # arguments (12, B), (6, B), (n_act, B)
        p = p_snap
        for sp in setpoints_t:
            _control_step_simd(x, acc, state, sp, road_t, p, core.S, core.h, *shared, summary_t, rod_update)
            p += core.S

    def run_env():
        for a in actions:
            env.step(a)

    def start(transposed: bool):
        arrays = (snap["x"], snap["acc"], snap["state"])
        return tuple(np.ascontiguousarray(v.T) if transposed else v.copy() for v in arrays)

    # agreement: both kernels reproduce core.step (the first calls also compile them)
    restore()
    run_core()
    last = core._summarise()
    x_ref, ms_ref = core.x.copy(), np.stack([last.tractor_ms, last.nose_ms], axis=1)
    scale = np.abs(x_ref).max(axis=0) + 1e-30
    errors = {}
    for name, run, transposed in (("scalar", run_scalar, False), ("simd", run_simd, True)):
        x, acc, state = start(transposed)
        run(x, acc, state)
        x, ms = (x.T, summary_t[:2].T) if transposed else (x, summary[:, :2])
        errors[name] = (float((np.abs(x - x_ref) / scale).max()), float(np.abs(ms - ms_ref).max() / ms_ref.max()))
        if not max(errors[name]) < 1e-9:
            raise SystemExit(f"{name} kernel disagrees with TowingCore.step: state {errors[name][0]:.2e}, "
                             f"mean squares {errors[name][1]:.2e} (relative)")

    def timed(fn, *args) -> float:
        t0 = time.perf_counter()
        fn(*args)
        return time.perf_counter() - t0

    n = args.num_envs * args.steps
    run_simd(*start(True), False)  # compile the variant
    times: dict[str, list[float]] = {"core": [], "scalar": [], "simd": [], "simd_fixed_rods": [], "env": []}
    for _ in range(args.repeats):  # interleaved, so machine noise hits all four alike
        restore()
        times["core"].append(timed(run_core))
        times["scalar"].append(timed(run_scalar, *start(False)))
        times["simd"].append(timed(run_simd, *start(True)))
        times["simd_fixed_rods"].append(timed(run_simd, *start(True), False))
        restore()
        times["env"].append(timed(run_env))
    venv.close()
    tc, ts, tv, tf, te = (statistics.median(times[k]) for k in ("core", "scalar", "simd", "simd_fixed_rods", "env"))
    rate = lambda t: n / t  # noqa: E731
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, numba {numba.__version__} "
          f"({numba.config.NUMBA_NUM_THREADS} threads), {os.cpu_count()} CPUs")
    print(f"{args.num_envs} envs, action_set={args.action_set}, {core.S} substeps, {args.steps} steps x {args.repeats} windows (medians)")
    for name, (e_x, e_ms) in errors.items():
        print(f"{name} kernel agrees with TowingCore.step: state {e_x:.1e}, mean squares {e_ms:.1e} (relative)")
    print(f"\ncore    numpy physics (TowingCore.step)       : {rate(tc):>12,.0f} env-steps/s")
    print(f"scalar  numba, one env per loop iteration     : {rate(ts):>12,.0f} env-steps/s   ({tc / ts:.1f}x core)")
    print(f"simd    numba, envs on the vectorised axis    : {rate(tv):>12,.0f} env-steps/s   ({tc / tv:.1f}x core)")
    print(f"        simd without the rod update (a bound) : {rate(tf):>12,.0f} env-steps/s   ({rate(tf) / TARGET:.3f} of 5M)")
    print(f"env     numpy TowSlipOutVectorEnv.step        : {rate(te):>12,.0f} env-steps/s")
    print(f"        of which not physics (env - core)     : {rate(te - tc):>12,.0f} env-steps/s")
    tk = min(ts, tv)
    best = tk + (te - tc)
    print(f"\ncompiled physics + numpy rest (best case env): {rate(best):>12,.0f} env-steps/s   ({rate(best) / TARGET:.3f} of 5M)")
    print(f"compiled physics alone (everything else free): {rate(tk):>12,.0f} env-steps/s   ({rate(tk) / TARGET:.3f} of 5M)")
    single(args.repeats)


def single(repeats: int, steps: int = 2000) -> None:
    """The single-env target (``step()`` at least as fast as Pendulum-v1): where the time goes.

    ``env.step`` from ``gymnasium.make`` (with its wrappers) against ``TowingCore.step`` at B = 1:
    the difference is what the env costs outside the physics (action check, observation, reward,
    info), which no physics kernel can remove.
    """
    def per_step(fn) -> float:
        t0 = time.perf_counter()
        fn()
        return (time.perf_counter() - t0) / steps

    pend = gym.make("Pendulum-v1")
    pend.reset(seed=0)
    pa = [pend.action_space.sample() for _ in range(steps)]
    env = gym.make("tow_env:TowSlipOut-v0")
    env.reset(seed=0)
    core = env.unwrapped.core
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1.0, 1.0, size=(steps,) + env.action_space.shape).astype(np.float32)
    sps = [core.actuators.setpoint(env.unwrapped.interface.check_action(a, None)) for a in acts]

    def run_pend():
        for a in pa:
            pend.step(a)

    def run_env():
        for a in acts:
            if env.step(a)[2]:
                env.reset()

    def run_core():
        for sp in sps:
            core.step(sp)

    t_p, t_e, t_c = [], [], []
    for _ in range(repeats):
        pend.reset(seed=0)
        t_p.append(per_step(run_pend))
        env.reset(seed=0)
        t_e.append(per_step(run_env))
        env.reset(seed=0)
        t_c.append(per_step(run_core))
    tp, te, tc = (statistics.median(t) for t in (t_p, t_e, t_c))
    print(f"\nsingle env, {steps} steps x {repeats} windows (medians, microseconds per step)")
    print(f"Pendulum-v1 env.step                      : {tp * 1e6:>9.1f} us")
    print(f"TowSlipOut-v0 env.step                    : {te * 1e6:>9.1f} us   ({tp / te:.4f} of Pendulum's rate)")
    print(f"  of which TowingCore.step (physics)      : {tc * 1e6:>9.1f} us")
    print(f"  of which not physics                    : {(te - tc) * 1e6:>9.1f} us   (free physics: {tp / (te - tc):.3f} of Pendulum's rate)")


if __name__ == "__main__":
    main()
