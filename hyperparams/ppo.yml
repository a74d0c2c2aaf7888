# rl-zoo3 hyperparameters for TowSlipOut-v0 (PPO, the default "clamp" action set): those of the
# project's configs/ppo_clamp.yaml (train.py), in rl-zoo3's format, except the policy (the shipped
# clamp policy uses agents.ppo.BoundedMeanPolicy, which rl-zoo3 does not know; here it is SB3's
# MlpPolicy, see agents/policies/README.md) and the observation. The command (docs/integrations.md):
#
#   python -m rl_zoo3.train --algo ppo --env TowSlipOut-v0 --gym-packages tow_env \
#       --conf-file hyperparams/ppo.yml --eval-env-kwargs road_split:"'validation'"
#
# No env_kwargs here, on purpose: rl-zoo3 2.9.2 builds its evaluation env without this file's
# env_kwargs (only those of the command line reach it), so env_kwargs that changed the observation
# (the shipped policies' road preview) would train on one observation and evaluate on another
# (a shape error at the first evaluation). Give env arguments on the command line, as both
# --env-kwargs and --eval-env-kwargs. tests/test_integration_zoo.py checks that this file has none.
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
