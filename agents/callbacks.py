"""What SB3 calls back during a ``train.py`` run, and the run's training curve.

Checkpoints (model and VecNormalize, atomically, every ``checkpoint_freq`` steps), the training
episode log, validation (``evaluations.npz`` written atomically, the best model kept in
``best/``, one line per evaluation against passive: ``eval_line``), passive's validation
reference and ``training_curve.png``. A write that fails (a full disk) raises an ``OSError``
naming the file (``tow_env.files.write_error``). A killed run leaves the
last complete checkpoint, log and curve behind; ``train.py --resume`` goes on from them.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
from pathlib import Path
from typing import Any, Callable

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecEnv

from tow_env.cli import UsageError
from tow_env.files import atomic_write, write_error
from tow_env.plots import png, pyplot

from .fixed import PassiveAgent
from .residual import find_residual
from .training import save_pair, write_json


class Checkpoint(BaseCallback):
    """Atomic model + VecNormalize checkpoints every ``freq`` env steps (0: only at the end).

    Saved at the start of a rollout, just after an update, so that a checkpoint's parameters and
    step count belong together; resuming discards the partial rollout collected since.
    """

    def __init__(self, run_dir: Path, freq: int, start_steps: int) -> None:
        super().__init__()
        self.folder, self.freq = run_dir / "checkpoints", freq
        self.next = (start_steps // freq + 1) * freq if freq else None

    def _save(self) -> None:
        n = self.num_timesteps
        save_pair(
            self.model,
            self.model.get_vec_normalize_env(),
            self.folder / f"model_{n}.zip",
            self.folder / f"vecnormalize_{n}.pkl",
        )

    def _on_rollout_start(self) -> None:
        if self.next is not None and self.num_timesteps >= self.next:
            self._save()
            self.next = (self.num_timesteps // self.freq + 1) * self.freq

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self._save()


class EpisodeLog(BaseCallback):
    """Append (timesteps, return, length) of every finished training episode to a CSV.

    Returns are VecMonitor's: raw env rewards, before VecNormalize.
    """

    def __init__(self, run_dir: Path, start_steps: int) -> None:
        super().__init__()
        self.path, self.start_steps = run_dir / "train_episodes.csv", start_steps

    def _on_training_start(self) -> None:
        # A resumed run keeps the episodes up to its checkpoint: that part is rewritten atomically
        # (a kill cannot lose it), then new episodes are appended. A torn last row is dropped.
        rows = [r for r in read_episode_rows(self.path) if float(r[0]) <= self.start_steps]
        buf = io.StringIO()
        csv.writer(buf).writerows([["timesteps", "return", "length"], *rows])
        atomic_write(self.path, buf.getvalue())
        try:
            self.file = open(self.path, "a", newline="")
        except OSError as exc:
            raise write_error(exc, self.path) from exc
        self.writer = csv.writer(self.file)

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            ep = info.get("episode")
            if ep is not None:
                try:
                    self.writer.writerow([self.num_timesteps, f"{ep['r']:.6g}", ep["l"]])
                except OSError as exc:
                    raise write_error(exc, self.path) from exc
        return True

    def _on_rollout_end(self) -> None:
        try:
            self.file.flush()
        except OSError as exc:
            raise write_error(exc, self.path) from exc

    def _on_training_end(self) -> None:
        try:
            self.file.close()
        except OSError as exc:
            raise write_error(exc, self.path) from exc


def read_episode_rows(path: Path) -> list[list[str]]:
    """Rows (timesteps, return, length) of ``train_episodes.csv``, skipping any that do not parse
    (the torn last line of a killed run); [] if there is no file."""
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        rows = list(csv.reader(f))[1:]
    good = []
    for r in rows:
        try:
            if len(r) == 3 and all(math.isfinite(float(v)) for v in r):
                good.append(r)
        except ValueError:
            continue
    return good


class AtomicEvalCallback(EvalCallback):
    """SB3's EvalCallback, but ``evaluations.npz`` is written atomically (SB3 writes it in place),
    and after each evaluation one line to ``report`` (a function of one string; None: silent):
    ``eval at <steps> steps: validation return <mean> (passive <mean>, <change> %)``, with passive's
    returns on the same validation episodes (``passive_validation``) in ``passive_returns``.
    """

    report: Callable[[str], object] | None = None
    passive_returns: list[float] | None = None

    def _on_step(self) -> bool:
        final = self.log_path
        if final is None:
            return super()._on_step()
        done = len(self.evaluations_timesteps)
        self.log_path = buffer = io.BytesIO()  # np.savez writes into it; the file is written below
        try:
            go_on = super()._on_step()
        finally:
            self.log_path = final
        if buffer.tell():
            atomic_write(final + ".npz", buffer.getvalue())
        if len(self.evaluations_timesteps) > done and self.report is not None:
            self.report(eval_line(self.num_timesteps, self.evaluations_results[-1], self.passive_returns))
        return go_on


def eval_line(steps: int, returns: list[float], passive: list[float] | None) -> str:
    """``eval at <steps> steps: validation return <mean> (passive <mean>, <change> %)``; the change is
    in % of passive's |mean| (positive: better than passive)."""
    mean = float(np.mean(returns))
    line = f"eval at {steps} steps: validation return {mean:.1f}"
    if passive:
        p = float(np.mean(passive))
        line += f" (passive {p:.1f}, {100.0 * (mean - p) / abs(p):+.1f} %)" if p else f" (passive {p:.1f})"
    return line


class SaveBest(BaseCallback):
    """EvalCallback's ``callback_on_new_best``: model, VecNormalize and config into ``best/``."""

    def __init__(self, run_dir: Path) -> None:
        super().__init__()
        self.run_dir = run_dir

    def _on_step(self) -> bool:
        best = self.run_dir / "best"
        save_pair(self.model, self.model.get_vec_normalize_env(), best / "model.zip", best / "vecnormalize.pkl")
        record = json.loads((self.run_dir / "config.json").read_text())
        record["best_timesteps"] = self.num_timesteps
        write_json(best / "config.json", record)
        return True


def make_eval_callback(
    run_dir: Path,
    s: dict[str, Any],
    val_env: VecEnv,
    start_steps: int,
    report: Callable[[str], object] | None = print,
    passive_returns: list[float] | None = None,
) -> AtomicEvalCallback:
    """EvalCallback on the validation env; a resumed run keeps the evaluations up to its checkpoint.

    ``report`` gets the line of each evaluation against ``passive_returns`` (``eval_line``).
    """
    ev = AtomicEvalCallback(
        val_env,
        callback_on_new_best=SaveBest(run_dir),
        n_eval_episodes=s["eval_episodes"],
        eval_freq=max(s["eval_freq"] // s["n_envs"], 1),
        log_path=str(run_dir),
        deterministic=True,
        verbose=0,
    )
    ev.report, ev.passive_returns = report, passive_returns
    old = run_dir / "evaluations.npz"
    if start_steps and old.is_file():
        try:
            with np.load(old) as d:
                keep = d["timesteps"] <= start_steps
                ev.evaluations_timesteps = d["timesteps"][keep].tolist()
                ev.evaluations_results = d["results"][keep].tolist()
                ev.evaluations_length = d["ep_lengths"][keep].tolist()
        except Exception as exc:  # noqa: BLE001  (truncated or foreign file)
            raise UsageError(
                f"cannot resume {run_dir}: corrupt evaluations.npz ({type(exc).__name__}: {exc}); "
                "move it away to resume without the earlier validation history"
            ) from None
        if ev.evaluations_results:
            ev.best_mean_reward = float(np.max(np.mean(ev.evaluations_results, axis=1)))
    return ev


def passive_validation(s: dict[str, Any], val_env: VecEnv) -> dict[str, list[float]]:
    """Passive's returns and lengths on the EvalCallback's validation episodes (the curve's reference)."""
    passive = PassiveAgent(s["env_kwargs"])
    residual = find_residual(val_env)
    with residual.direct() if residual is not None else contextlib.nullcontext():  # passive, not the base's
        returns, lengths = evaluate_policy(
            passive, val_env, n_eval_episodes=s["eval_episodes"], return_episode_rewards=True
        )
    return {"returns": [float(r) for r in returns], "lengths": [int(n) for n in lengths]}


def plot_training_curve(run_dir: Path, out: Path | None = None) -> Path:
    """``training_curve.png``: returns against env steps (top) and validation gain over passive (bottom).

    Top: training episode returns (VecMonitor, stochastic policy, random speeds) with their running
    mean, the validation return (deterministic, mean over the validation roads) and passive on the
    same roads. Bottom: the validation return's change against passive in % of passive's mean
    |return| with its 95 % t-interval, paired per road when every episode ran to its time limit.
    """
    import scipy.stats

    plt = pyplot()
    out = out or run_dir / "training_curve.png"
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(7, 6), sharex=True, height_ratios=(3, 2))
    record = json.loads((run_dir / "config.json").read_text()) if (run_dir / "config.json").is_file() else {}
    passive = record.get("passive_validation")
    rows = read_episode_rows(run_dir / "train_episodes.csv")
    lines = []
    if rows:
        data = np.array(rows, dtype=float)
        ax.plot(data[:, 0], data[:, 1], ".", ms=1.5, alpha=0.2, color="0.6", label="training episode return")
        k = min(200, len(data))
        smooth = np.convolve(data[:, 1], np.ones(k) / k, mode="valid")
        ax.plot(data[k - 1 :, 0], smooth, color="0.2", lw=1, label=f"training, running mean of {k} episodes")
        lines.append(smooth)
    path = run_dir / "evaluations.npz"
    if path.is_file():
        with np.load(path) as d:
            t, r, n = d["timesteps"], d["results"], d["ep_lengths"]
        if len(t):
            tq = scipy.stats.t.ppf(0.975, max(r.shape[1] - 1, 1))
            m = r.mean(axis=1)
            ax.plot(
                t, m, "o-", color="C0", ms=3, label=f"validation return (deterministic, mean of {r.shape[1]} roads)"
            )
            lines.append(m)
            if passive:
                p = np.array(passive["returns"])
                base = abs(p.mean())
                paired = (
                    len(p) == r.shape[1] and len(set(passive["lengths"])) == 1 and (n == passive["lengths"][0]).all()
                )
                diff = 100.0 * (r - p) / base if paired else 100.0 * (r - p.mean()) / base
                dm = diff.mean(axis=1)
                dci = tq * diff.std(axis=1, ddof=1) / np.sqrt(diff.shape[1]) if diff.shape[1] > 1 else 0 * dm
                bx.plot(
                    t,
                    dm,
                    "o-",
                    color="C0",
                    ms=3,
                    label="validation return - passive" + (" (paired per road)" if paired else ""),
                )
                bx.fill_between(t, dm - dci, dm + dci, color="C0", alpha=0.2)
    if passive:
        ax.axhline(
            np.mean(passive["returns"]), color="C3", ls="--", lw=1, label="passive (action 0), same validation roads"
        )
        bx.axhline(0.0, color="C3", ls="--", lw=1)
    best = run_dir / "best" / "config.json"
    if best.is_file():
        for a in (ax, bx):
            a.axvline(
                json.loads(best.read_text())["best_timesteps"],
                color="C2",
                ls=":",
                lw=1,
                label="best on validation (best/)" if a is ax else None,
            )
    if lines:  # zoom on the curves, not on the spread of single training episodes
        lo, hi = min(x.min() for x in lines), max(x.max() for x in lines)
        if passive:
            lo, hi = min(lo, np.mean(passive["returns"])), max(hi, np.mean(passive["returns"]))
        pad = 0.15 * (hi - lo) + 1e-9
        ax.set_ylim(lo - pad, hi + pad)
    ax.set_ylabel("episode return (20 s)")
    ax.set_title(run_dir.name, fontsize=8)
    bx.set_ylabel("change vs passive (%)")
    bx.set_xlabel("env steps")
    for a in (ax, bx):
        if a.get_legend_handles_labels()[0]:  # a run too short for an episode or an evaluation has none
            a.legend(fontsize=7, loc="lower right")
        else:
            a.text(0.5, 0.5, "no finished episode or evaluation yet", ha="center", va="center", transform=a.transAxes)
    for a in (ax, bx):
        a.grid(alpha=0.3)
    fig.tight_layout()
    atomic_write(out, png(fig, tight=False))
    return out
