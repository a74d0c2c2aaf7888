"""TorchRL: ``GymEnv("tow_env:TowSlipOut-v0")`` passes ``check_env_specs`` (extra ``[torchrl]``)."""

from __future__ import annotations

import pytest

pytest.importorskip("torchrl", reason="TorchRL is an optional extra: pip install -e '.[torchrl]'")

import torch  # noqa: E402
from torchrl.envs import GymEnv, RewardSum, SerialEnv, StepCounter, TransformedEnv  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

import tow_env  # noqa: E402, F401  (registers TowSlipOut-v0)

ENV_ID = "tow_env:TowSlipOut-v0"


@pytest.mark.parametrize("action_set, n_act", [("clamp", 4), ("active", 5)])
def test_gym_env_passes_check_env_specs(action_set, n_act):
    env = GymEnv(ENV_ID, action_set=action_set)
    check_env_specs(env, seed=0)
    assert env.action_spec.shape == (n_act,)
    assert torch.equal(env.action_spec.space.low, -torch.ones(n_act))
    env.close()


def test_rollout_with_transforms():
    env = TransformedEnv(GymEnv(ENV_ID, preview_points=5), StepCounter(max_steps=40))
    env.append_transform(RewardSum())
    check_env_specs(env, seed=0)
    td = env.rollout(100)  # stops at the first done: the 40-step truncation
    assert td.batch_size == (40,)
    assert td["next", "truncated"][-1].item() and not td["next", "terminated"].any()
    assert torch.isfinite(td["next", "observation"]).all()
    assert td["next", "episode_reward"][-1].item() == pytest.approx(td["next", "reward"].sum().item(), rel=1e-5)
    env.close()


def test_serial_batch_of_gym_envs():
    env = SerialEnv(2, lambda: GymEnv(ENV_ID))
    check_env_specs(env, seed=0)
    assert env.rollout(5).batch_size == (2, 5)
    env.close()


def test_native_vector_env_same_step_passes_check_env_specs():
    from gymnasium.vector import AutoresetMode
    from torchrl.envs import GymWrapper

    from tow_env.envs import TowSlipOutVectorEnv

    env = GymWrapper(TowSlipOutVectorEnv(num_envs=3, max_episode_steps=20, autoreset_mode=AutoresetMode.SAME_STEP))
    check_env_specs(env, seed=0)
    assert env.batch_size == (3,)
    td = env.rollout(25, break_when_any_done=False)  # across the 20-step truncation: restarts itself
    assert (
        td.batch_size == (3, 25) and td["next", "truncated"][:, 19].all() and torch.isfinite(td["next", "reward"]).all()
    )
    env.close()


def test_gym_env_with_num_envs_passes_check_env_specs():
    env = GymEnv(ENV_ID, num_envs=4)
    check_env_specs(env, seed=0)
    assert env.batch_size == (4,)
    assert env.rollout(10).batch_size == (4, 10)
    env.close()


def test_native_vector_env_infos_read_into_the_tensordict():
    """docs/integrations.md: every info entry is a number or a numeric array and every step has
    the same keys, so TorchRL reads them into its tensordicts (here with the native vector env
    and TorchRL's own info reader, given the entries' specs)."""
    from gymnasium.vector import AutoresetMode
    from torchrl.data import Unbounded
    from torchrl.envs import GymWrapper
    from torchrl.envs.libs.gym import default_info_dict_reader

    from tow_env.envs import TowSlipOutVectorEnv

    env = GymWrapper(TowSlipOutVectorEnv(num_envs=3, max_episode_steps=20, autoreset_mode=AutoresetMode.SAME_STEP))
    dtypes = {"road_seed": torch.int64, "cruise_speed_kmh": torch.float64, "tractor_acc_rms": torch.float64}
    specs = {key: Unbounded(shape=(3,), dtype=dtype) for key, dtype in dtypes.items()}
    env.set_info_dict_reader(default_info_dict_reader(list(dtypes), spec=specs))
    td = env.rollout(5, break_when_any_done=False)
    speeds = td["next", "cruise_speed_kmh"]
    assert td["next", "road_seed"].shape == (3, 5) and (td["next", "road_seed"] == td["next", "road_seed"][:, :1]).all()
    assert ((speeds >= 10.0) & (speeds <= 40.0)).all() and (td["next", "tractor_acc_rms"] > 0.0).all()
    env.close()
