"""Figures as PNG bytes: the helpers every script draws with (``pyplot``, ``png``), and the
reproduction's figures in the layout of the paper's Figs. 3-10."""

from __future__ import annotations

import io
from typing import Any

import numpy as np
import scipy.signal

MODE_STYLE = {
    "none": dict(color="tab:blue", ls="-", label="none (unconstrained)"),
    "both-ends": dict(color="tab:red", ls="-", label="both-ends (physical)"),
    "unreacted": dict(color="tab:gray", ls="--", label="unreacted (hypothesis)"),
    "grounded": dict(color="tab:green", ls=":", label="grounded (hypothesis)"),
}


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def png(fig: Any, tight: bool = True) -> bytes:
    """The figure as PNG bytes at 110 dpi (cropped to its content if ``tight``); the figure is closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, **({"bbox_inches": "tight"} if tight else {}))
    pyplot().close(fig)
    return buf.getvalue()


def reproduction_figures(
    res: dict[str, Any], modes: tuple[str, ...], speeds: tuple[float, ...], paper: dict[str, Any]
) -> dict[str, bytes]:
    """Return ``{file name: PNG bytes}`` for the time-domain, PSD, sweep and road figures of
    ``reproduce.run``'s result, for its constraint ``modes`` and ``speeds``, beside the ``paper``'s values."""
    plt = pyplot()

    from .road import iso8608_psd

    MODES, SPEEDS, PAPER = modes, speeds, paper  # noqa: N806  (the names the figures are drawn with)

    s = res["_series"]
    t, acc, window = s["t"], s["acc"], s["window"]
    figs: dict[str, bytes] = {}
    what = ("tractor CG", "nose gear")

    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    t0 = res["config"]["settle_time"]
    show = (t >= t0) & (t <= t0 + 10.0)
    for i, v in enumerate(SPEEDS):
        for k in range(2):
            ax = axes[k, i]
            for j, m in enumerate(MODES):
                if m in ("none", "both-ends"):
                    ax.plot(t[show], acc[i, j, 0, show, k], lw=0.8, **MODE_STYLE[m])
            ax.set_title(f"{what[k]} vertical acceleration, {v:.0f} km/h (road seed {res['config']['first_seed']})")
            ax.set_ylabel("m/s²")
            ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle("Time domain, class A road (cf. paper Figs. 4-7 (a))")
    figs["time_domain.png"] = png(fig)

    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    f, pxx = s["f"], s["pxx"]
    for i, v in enumerate(SPEEDS):
        for k in range(2):
            ax = axes[k, i]
            for j, m in enumerate(MODES):
                ax.semilogy(f, pxx[i, j, :, k], lw=0.9, **MODE_STYLE[m])
            ax.set_xlim(0, 20)
            top = pxx[i, :, :, k].max()
            ax.set_ylim(top * 1e-7, top * 3.0)  # seven decades: the band edge, not roundoff
            ax.set_title(f"{what[k]} PSD, {v:.0f} km/h (mean of {acc.shape[2]} roads)")
            ax.set_ylabel("(m/s²)²/Hz")
            ax.grid(alpha=0.3, which="both")
    axes[0, 0].axvline(PAPER["tractor_peak_hz_10kmh_constrained"], color="k", ls=":", lw=1, label="paper's peak")
    for fp in PAPER["nose_peak_hz_40kmh"]:
        axes[1, 1].axvline(fp, color="k", ls=":", lw=1)
    for ax in axes[1]:
        ax.set_xlabel("frequency (Hz)")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(
        f"Acceleration PSDs (Welch, {f[1] - f[0]:.2g} Hz bins; cf. paper Figs. 4-7 (b)); dotted: the paper's peak frequencies"
    )
    figs["psd.png"] = png(fig)

    sweep = res["angle_sweep"]
    ang = np.asarray(sweep["angles_deg"])
    modes = list(sweep["tractor_rms"])
    fig, axes = plt.subplots(1, len(modes), figsize=(6.2 * len(modes), 4.6), constrained_layout=True)
    for ax, m in zip(np.atleast_1d(axes), modes):
        grid = np.asarray(sweep["tractor_rms"][m]["paired_change_pct_grid"])
        im = ax.pcolormesh(
            ang, ang, grid.T, shading="nearest", cmap="coolwarm", vmin=-np.abs(grid).max(), vmax=np.abs(grid).max()
        )
        fig.colorbar(im, ax=ax, label="tractor RMS change vs 63/64 (%)")
        a1, a2 = sweep["tractor_rms"][m]["argmin_deg"]
        ax.plot(a1, a2, "k*", ms=12, label=f"minimum {a1:.0f}/{a2:.0f}")
        ax.plot(63, 64, "wo", mec="k", label="paper's 63/64")
        ax.set_xlabel("front angle α1 (deg)")
        ax.set_ylabel("rear angle α2 (deg)")
        ax.set_title(f"{m}: 63/64 gives {sweep['tractor_rms'][m]['at_63_64']:.2f} m/s²")
        ax.legend(fontsize=8, loc="lower left")
    fig.suptitle(
        f"Clamp-angle sweep, 40 km/h, paired over {len(sweep['seeds'])} roads (cf. paper Fig. 8: min 2.84 m/s² at 63/64)"
    )
    figs["angle_sweep.png"] = png(fig)

    fs = res["force_sweep"]
    fig, ax = plt.subplots(figsize=(7, 4.2))
    pre = np.asarray(fs["preloads_n"])
    for m, val in fs["tractor_rms"].items():
        ax.errorbar(
            pre,
            val["mean"],
            yerr=val["std"],
            capsize=3,
            marker="o",
            ms=4,
            **{k: v for k, v in MODE_STYLE[m].items() if k != "ls"},
        )
    lo, hi = PAPER["fig10_tractor_rms_range"]
    ax.axhspan(lo, hi, color="orange", alpha=0.4, label="paper Fig. 10 (3.83-3.86)")
    ax.axhline(PAPER["fig8_min_tractor_rms"], color="orange", ls="--", label="paper Fig. 8 minimum (2.84)")
    ax.set_xlabel("clamp preload F1 = F2 (N)")
    ax.set_ylabel("tractor CG RMS (m/s²)")
    ax.set_title("Clamp-force sweep at 63/64 deg, 40 km/h (error bars: spread between roads)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    figs["force_sweep.png"] = png(fig)

    road = s["road"]  # (speeds, seeds, n_t, 3)
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    for i, v in enumerate(SPEEDS):
        axes[0].plot(t[show], 1e3 * road[i, 0, show, 0], lw=0.8, label=f"{v:.0f} km/h")
        fr, pr = scipy.signal.welch(
            road[i][:, window, 0], fs=1.0 / res["config"]["dt"], nperseg=min(4096, int(window.sum())), axis=-1
        )
        nr = fr / (v / 3.6)
        sel = (nr > 0.02) & (nr < 2.83)
        axes[1].loglog(nr[sel], pr.mean(axis=0)[sel] * (v / 3.6), lw=0.9, label=f"front axle, {v:.0f} km/h")
    n = np.geomspace(0.011, 2.83, 100)
    axes[1].loglog(n, iso8608_psd(n, "A"), "k--", label="ISO 8608 class A")
    axes[0].set_xlabel("time (s)")
    axes[0].set_ylabel("road height under the front axle (mm)")
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("spatial frequency (cycle/m)")
    axes[1].set_ylabel("G_q (m³)")
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
    fig.suptitle("Class A road input (cf. paper Fig. 3)")
    figs["road.png"] = png(fig)
    return figs
