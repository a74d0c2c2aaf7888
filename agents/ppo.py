"""``PPOAgent``: a policy trained by ``train.py`` (SB3 PPO, or SAC), with its normalisation.

A policy directory (a ``train.py`` run directory, its ``best/``, or a shipped ``agents/policies/ppo_*``)
holds ``model.zip`` (the SB3 model), ``vecnormalize.pkl`` (the training ``VecNormalize``: its
observation statistics are applied before the policy; its reward scaling is not needed to act)
and ``config.json`` (the training settings; ``settings.env_kwargs`` is the env configuration the
policy was trained in, so an evaluator builds the matching env from ``agent.env_kwargs``).

``BoundedMeanPolicy`` (the shipped policies' class) lives here so that ``PPO.load`` finds it
wherever ``agents`` is importable.
"""

from __future__ import annotations

import json
import math
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from torch import nn

from tow_env._jit import bits_float, jit_ieee, jit_inline
from tow_env.dynamics import INV_LN2, LN2_HI, LN2_LO

from .base import Agent

MODEL_FILE, VECNORM_FILE, CONFIG_FILE = "model.zip", "vecnormalize.pkl", "config.json"


class _NoOptimizer:
    """The optimizer of a policy loaded to act (``PPOAgent.load``): none.

    Building SB3's Adam imports ``torch._dynamo`` (~1 s); acting never steps an optimizer. The
    saved optimizer state is accepted and dropped (the saved weights are loaded as they are).
    """

    def __init__(self, params: Any, **kwargs: Any) -> None:
        pass

    def load_state_dict(self, state: Any, strict: bool = True) -> None:
        pass


def _load_to_act(algo: Any, model_path: Path) -> Any:
    """``algo.load(model_path)`` without building the optimizers its policy would need to learn."""
    from stable_baselines3.common.save_util import json_to_data

    with zipfile.ZipFile(model_path) as archive:
        data = json_to_data(archive.read("data").decode())
    custom = {"policy_kwargs": {**data.get("policy_kwargs", {}), "optimizer_class": _NoOptimizer}}
    return algo.load(model_path, device="cpu", custom_objects=custom)


class BoundedMeanPolicy(ActorCriticPolicy):
    """SB3's ``MlpPolicy`` with the Gaussian's mean bounded to the action range: ``tanh`` after ``action_net``.

    Why: PPO's Gaussian mean is unbounded and the env clips actions to [-1, 1]. A mean far outside
    the range makes the executed action a constant bound, free of the exploration noise, and in
    TowSlipOut noise costs reward (the effort term on clamp-action changes; a random active force
    shakes the tractor). So PPO learns to saturate: a bang-bang policy whose deterministic actions
    score worse than passive on validation roads (measured: ``agents/policies/README.md``). With the mean
    inside (-1, 1) the deterministic action stays inside the range and every sample keeps noise.
    Sampling, log-probabilities and the learned state-independent ``log_std`` are SB3's.
    """

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)  # orthogonal init and optimizer on the same parameters
        self.action_net = nn.Sequential(self.action_net, nn.Tanh())


def _require(path: Path) -> Path:
    if not path.is_file():
        raise FileNotFoundError(f"policy file not found: {path}")
    return path


def _mean_is_the_action(policy: Any) -> bool:
    """Whether ``policy``'s deterministic action is its Gaussian's mean, clipped to the action box."""
    return (
        isinstance(policy, ActorCriticPolicy)
        and isinstance(policy.action_dist, DiagGaussianDistribution)
        and isinstance(policy.action_space, spaces.Box)
        and not policy.squash_output
    )


# Activations the compiled actor computes (``_ACTIVATIONS``' codes in ``_mlp_rows``).
_ACTIVATIONS = {nn.Identity: 0, nn.Tanh: 1, nn.ReLU: 2}
# (e^r - 1) / r = sum r^k / (k + 1)!, highest power first, to r^13: the next term is below
# 1.2e-17 of the sum for |r| <= ln(2) / 2.
_EXPM1_TAYLOR = tuple(1.0 / math.factorial(k + 1) for k in range(13, -1, -1))
_TANH_ONE = 20.0  # tanh(x) rounds to 1 for x >= 19.06: 1 - tanh(20) = 8.5e-18, below half an ulp of 1


@jit_inline
def _tanh(x):  # pragma: no cover - compiled
    """``tanh x`` as arithmetic, ``expm1(2|x|) / (expm1(2|x|) + 2)`` with the sign of ``x``, for the
    reason of ``tow_env.dynamics.rod_power``: libm's ``tanh`` is a call per element that no loop
    vectorises, this is a few dozen operations that do (6,400 values, a batch of 50 rows' two
    64-wide layers: 48 us by libm, 7.9 us by this, in a scratch timing), the same IEEE
    operations on every CPU. ``expm1(y) = 2^k expm1(r) + (2^k - 1)`` with
    ``y = k ln 2 + r``, ``|r| <= ln(2) / 2`` (both terms exact but for one rounding each). Within
    4 ulp of the C library's ``tanh`` (``tests/test_agents.py``); NaN stays NaN."""
    ax = abs(x)
    ax = _TANH_ONE if ax > _TANH_ONE else ax
    y = 2.0 * ax
    k = np.floor(y * INV_LN2 + 0.5)
    r = (y - k * LN2_HI) - k * LN2_LO
    # Horner's steps written out: a loop over the tuple vectorises with its caller's loop over
    # outputs only if LLVM unrolls it fully, which it did for 12 and 14 terms and not for 16 or
    # 17 (scratch builds: no packed arithmetic in the machine code); written out, it does not
    # hang on that heuristic.
    c = _EXPM1_TAYLOR
    q = c[0] * r + c[1]
    q = q * r + c[2]
    q = q * r + c[3]
    q = q * r + c[4]
    q = q * r + c[5]
    q = q * r + c[6]
    q = q * r + c[7]
    q = q * r + c[8]
    q = q * r + c[9]
    q = q * r + c[10]
    q = q * r + c[11]
    q = q * r + c[12]
    q = q * r + c[13]
    scale = bits_float(np.int64(k + 1023.0) << 52)  # 2^k, k in [0, 58]
    em = scale * (r * q) + (scale - 1.0)
    return math.copysign(em / (em + 2.0), x)


@jit_ieee
def _mlp_rows(x, params, layers, out):  # pragma: no cover - compiled
    """``out[r] = layer_L(... layer_1(x[r]))`` in float64: each layer's output ``j`` the bias plus
    ``w[j, i] x[i]`` summed over ``i`` in order, then its activation (``layers`` rows: inputs,
    outputs, the offsets in ``params`` of the weights, stored transposed (``w[j, i]`` at
    ``i * outputs + j``), and of the biases, the activation's code in ``_ACTIVATIONS``).

    The loop over the outputs ``j`` is innermost: every output's sum still runs over ``i`` in
    order (no sum is reassociated, so the bits are the same on every CPU and for any batch),
    and the compiler vectorises across outputs, for one row as for a batch. ``jit_ieee``: the one
    division (``_tanh``'s, by at least 2) needs no zero check, which would keep its loop scalar."""
    n_rows = x.shape[0]
    width = 1
    for k in range(layers.shape[0]):
        width = max(width, layers[k, 0], layers[k, 1])
    a = np.empty((n_rows, width))
    b = np.empty((n_rows, width))
    a[:, : x.shape[1]] = x
    for k in range(layers.shape[0]):
        n_in, n_out, w0, b0, act = layers[k, 0], layers[k, 1], layers[k, 2], layers[k, 3], layers[k, 4]
        # Views of the layer, so that the loops index by ``i`` and ``j`` alone: ``params[w0 + ...]``
        # would carry numba's check for a negative index, and the loop would gather, not load
        # (measured: 2-4x slower).
        w = params[w0 : w0 + n_in * n_out].reshape((n_in, n_out))
        bias = params[b0 : b0 + n_out]
        for r in range(n_rows):
            for j in range(n_out):
                b[r, j] = bias[j]
            for i in range(n_in):
                ai = a[r, i]
                for j in range(n_out):
                    b[r, j] += w[i, j] * ai
            if act == 1:
                for j in range(n_out):
                    b[r, j] = _tanh(b[r, j])
            elif act == 2:
                for j in range(n_out):
                    if b[r, j] < 0.0:
                        b[r, j] = 0.0
        a, b = b, a
    out[:, :] = a[:, : out.shape[1]]


class _Actor:
    """A policy's deterministic actor (features, ``mlp_extractor.policy_net``, ``action_net``) as a
    chain of dense layers computed by ``_mlp_rows``, or None (``of``) if it is not one.

    Why not torch: torch's float32 matrix products take the CPU's widest SIMD code (AVX-512 on one
    machine, AVX2 on another), which sum in other orders and round the actions' last bits
    otherwise; in the contact-rich tasks those bits grow into the leaderboard's printed digits
    (measured: 12 PPO rows of ``evaluate.py --suite`` moved between an AMD AVX2 and an Intel
    AVX-512 machine). The same weights in float64, summed in a fixed order without reassociation
    (numba keeps IEEE order unless told otherwise) and with a ``tanh`` of IEEE operations
    (``_tanh``), give the same bits on every CPU. The actions agree with torch's float32 ones to
    its rounding (``tests/test_train.py``).
    """

    def __init__(self, params: np.ndarray, layers: np.ndarray, sources: list[th.Tensor]) -> None:
        self.params, self.layers = params, layers
        self.n_out = int(layers[-1, 1])
        self._sources = sources  # the torch weights copied, and their in-place change counters then
        self._versions = [t._version for t in sources]

    def is_current(self) -> bool:
        """Whether none of the weights copied has changed since: torch counts every in-place change
        of a tensor (an optimiser's step, ``load_state_dict``, SB3's ``set_parameters``), so a model
        trained on after the copy is caught."""
        return all(t._version == v for t, v in zip(self._sources, self._versions))

    @classmethod
    def of(cls, policy: ActorCriticPolicy) -> "_Actor | None":
        from stable_baselines3.common.torch_layers import FlattenExtractor

        if not isinstance(policy.pi_features_extractor, FlattenExtractor) or len(policy.observation_space.shape) != 1:
            return None
        head = policy.action_net if isinstance(policy.action_net, nn.Sequential) else [policy.action_net]
        modules = [*policy.mlp_extractor.policy_net, *head]
        dense: list[list[Any]] = []  # [weight, bias, activation code]
        sources: list[th.Tensor] = []
        for module in modules:
            if isinstance(module, nn.Linear):
                sources += [p for p in (module.weight, module.bias) if p is not None]
                bias = module.bias if module.bias is not None else th.zeros(module.out_features)
                dense.append([module.weight.detach().double().numpy(), bias.detach().double().numpy(), 0])
            elif type(module) in _ACTIVATIONS and dense and dense[-1][2] == 0:
                dense[-1][2] = _ACTIVATIONS[type(module)]
            else:
                return None  # another module, or two activations in a row: torch computes it
        if not dense or dense[0][0].shape[1] != policy.observation_space.shape[0]:
            return None
        params, layers, at = [], [], 0
        for w, b, act in dense:
            layers.append([w.shape[1], w.shape[0], at, at + w.size, act])
            params += [w.T.ravel(), b]  # transposed: _mlp_rows' layout
            at += w.size + b.size
        return cls(np.ascontiguousarray(np.concatenate(params)), np.array(layers, dtype=np.int64), sources)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.ascontiguousarray(obs, dtype=np.float64).reshape(-1, int(self.layers[0, 0]))
        out = np.empty((x.shape[0], self.n_out))
        _mlp_rows(x, self.params, self.layers, out)
        return out


def _policy_mean(policy: ActorCriticPolicy, obs: np.ndarray, actor: _Actor | None = None) -> np.ndarray:
    """``policy.predict(obs, deterministic=True)`` for a batch (B, n_obs) float32: the Gaussian's
    mean clipped to the action box, without predict's per-call overhead (~0.6 ms: the modules' mode
    set, the checks, the ``Normal`` it builds to return its mean). With ``actor`` (``_Actor.of``
    the policy) computed by it, in float64 (its docstring: why); else by the same torch modules on
    the same tensor in the same order as predict, so the same bits."""
    if actor is not None:
        mean = actor(obs)
    else:
        if policy.training:
            policy.set_training_mode(False)
        with th.no_grad():
            features = BasePolicy.extract_features(policy, th.as_tensor(obs), policy.pi_features_extractor)
            mean = policy.action_net(policy.mlp_extractor.forward_actor(features)).numpy()
    action = mean.reshape((-1, *policy.action_space.shape))
    return np.clip(action, policy.action_space.low, policy.action_space.high)


class PPOAgent(Agent):
    """A trained SB3 policy behind the agents' ``predict`` protocol.

    :param model: the SB3 model (``PPO`` or ``SAC``).
    :param obs_rms: the training ``VecNormalize``'s observation statistics (``RunningMeanStd``),
        or None if observations were not normalised.
    :param clip_obs: ``VecNormalize.clip_obs``; ``epsilon``: ``VecNormalize.epsilon``.
    :param config: the run's ``config.json`` contents.
    :param policy_dir: where it was loaded from (for ``describe``).
    """

    name = "ppo"

    def __init__(
        self, model: Any, obs_rms: Any, clip_obs: float, epsilon: float, config: dict[str, Any], policy_dir: Path | str
    ) -> None:
        super().__init__(config["settings"]["env_kwargs"])
        self.model, self.obs_rms, self.clip_obs, self.epsilon = model, obs_rms, float(clip_obs), float(epsilon)
        self.config, self.policy_dir = config, Path(policy_dir)
        # (the policy, its compiled deterministic actor or None: ``_Actor.of``), made at the first act
        # and again when the policy or its weights changed
        self._actor: tuple[ActorCriticPolicy, _Actor | None] | None = None
        expected = model.observation_space.shape
        if expected != (self.layout.n_obs,):
            raise ValueError(
                f"{self.policy_dir}: model observes {expected}, but its env_kwargs give ({self.layout.n_obs},)"
            )

    @classmethod
    def load(cls, policy_dir: str | Path) -> "PPOAgent":
        """Load ``model.zip``, ``vecnormalize.pkl`` and ``config.json`` from ``policy_dir``.

        :raises FileNotFoundError: a file is missing (the message names it).
        :raises ValueError: a file is corrupt or does not belong to this env (the message names it).
        """
        from stable_baselines3 import PPO, SAC

        policy_dir = Path(policy_dir)
        if not policy_dir.is_dir():
            raise FileNotFoundError(f"policy directory not found: {policy_dir}")
        config_path = _require(policy_dir / CONFIG_FILE)
        model_path = _require(policy_dir / MODEL_FILE)
        vecnorm_path = _require(policy_dir / VECNORM_FILE)
        try:
            config = json.loads(config_path.read_text())
            algo = config["settings"]["algo"]
            config["settings"]["env_kwargs"]["action_set"]
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"corrupt policy config {config_path}: {type(exc).__name__}: {exc}") from None
        if algo not in ("ppo", "sac"):
            raise ValueError(f"{config_path}: unknown algo {algo!r}")
        try:
            model = _load_to_act(PPO if algo == "ppo" else SAC, model_path)
        except (
            zipfile.BadZipFile,
            KeyError,
            ValueError,
            RuntimeError,
            EOFError,
            pickle.UnpicklingError,
            AssertionError,
        ) as exc:  # SB3 asserts on a zip without data
            raise ValueError(f"corrupt model file {model_path}: {type(exc).__name__}: {exc}") from None
        try:
            with open(vecnorm_path, "rb") as f:
                vecnorm = pickle.load(f)
            obs_rms = vecnorm.obs_rms if vecnorm.norm_obs else None
            clip_obs, epsilon = vecnorm.clip_obs, vecnorm.epsilon
        except (
            pickle.UnpicklingError,
            EOFError,
            AttributeError,
            ImportError,
            IndexError,
            TypeError,
            ValueError,
        ) as exc:
            raise ValueError(f"corrupt normalisation file {vecnorm_path}: {type(exc).__name__}: {exc}") from None
        if config["settings"].get("residual") is not None:  # trained on top of a base controller
            cls = ResidualPPOAgent
        return cls(model, obs_rms, clip_obs, epsilon, config, policy_dir)

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """Observations as the policy saw them in training (``VecNormalize.normalize_obs``)."""
        if self.obs_rms is None:
            return obs.astype(np.float32)
        z = (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    def _act(self, obs: np.ndarray, state: np.ndarray | None) -> tuple[np.ndarray, None]:
        policy = self.model.policy
        if self.deterministic and _mean_is_the_action(policy):
            made = self._actor
            if made is None or made[0] is not policy or (made[1] is not None and not made[1].is_current()):
                made = self._actor = (policy, _Actor.of(policy))
            action = _policy_mean(policy, self.normalize_obs(obs), made[1])
        else:
            action, _ = self.model.predict(self.normalize_obs(obs), deterministic=self.deterministic)
        return np.asarray(action, dtype=np.float64), None

    def describe(self) -> dict[str, Any]:
        """Where the policy came from and what it observes."""
        s = self.config["settings"]
        return {
            "name": self.name,
            "policy_dir": str(self.policy_dir),
            "algo": s["algo"],
            "action_set": s["action_set"],
            "timesteps": int(self.model.num_timesteps),
            "seed": s["seed"],
            "observation": list(self.layout.names),
        }


class ResidualPPOAgent(PPOAgent):
    """A policy trained as a residual on a base controller (``agents.residual``): acts as their sum.

    The state is the base agent's (the preview LQR's road memory, for instance).
    """

    def __init__(self, *args: Any, **kw: Any) -> None:
        super().__init__(*args, **kw)
        from .residual import channel_index, check_residual, make_base

        self.residual = check_residual(self.config["settings"]["residual"], self.layout.action_set)
        self.columns = channel_index(self.residual, self.layout.action_set)
        self.base = make_base(self.residual, self.env_kwargs)
        if self.base.layout.names != self.layout.names:
            raise ValueError(f"{self.policy_dir}: the base agent {self.residual['base']} observes other quantities")
        self.stateful = self.base.stateful

    def initial_state(self, n: int) -> np.ndarray:
        return self.base.initial_state(n)

    def _act(self, obs: np.ndarray, state: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
        from .residual import combine

        self.base.deterministic = True
        base_action, state = self.base._act(obs, state)
        residual, _ = super()._act(obs, None)
        return combine(base_action, residual, self.residual["scale"], self.columns).astype(np.float64), state

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "residual_on": self.residual["base"],
            "residual_scale": self.residual["scale"],
            "residual_channels": self.residual["channels"],
        }
