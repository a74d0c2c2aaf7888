# rl-zoo3 hyperparameters for TowSlipOut-v0 (PPO, "clamp" action set). The values mirror the
# project's own configs/ppo_clamp.yaml (train.py), written in rl-zoo3's format, except the policy:
# the shipped clamp policy uses agents.ppo.BoundedMeanPolicy (a tanh-bounded mean), which rl-zoo3
# does not know; here it is SB3's plain MlpPolicy (see agents/policies/README.md for the difference):
#
#   python -m rl_zoo3.train --algo ppo --env TowSlipOut-v0 --gym-packages tow_env \
#       --conf-file hyperparams/ppo.yml
#
# `--gym-packages tow_env` imports tow_env, which registers TowSlipOut-v0 with gymnasium.
# rl-zoo3 steps n_envs single envs in a DummyVecEnv (not the native vector env) and, with its
# default --eval-freq, evaluates on the same env_kwargs (training roads); see
# docs/integrations.md for evaluating on the validation roads instead.
TowSlipOut-v0:
  policy: 'MlpPolicy'
  n_timesteps: !!float 3e6
  n_envs: 16
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0, 'clip_reward': 10.0}"
  n_steps: 512
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-1.0, ortho_init=True)"
  env_kwargs:
    action_set: clamp
    preview_points: 10
    preview_distance: 5.0
