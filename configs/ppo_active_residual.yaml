# PPO on TowSlipOutActive-v0 as a residual on preview LQR (agents.residual): the active force is
# preview LQR's plus the policy's correction (scale 0.2 of the force range, the force channel
# only: the setting that kept LQR's gain on the cradle, configs/ppo_cradle_residual.yaml).
# The stand-alone policy (agents/policies/ppo_active, sensors and preview only) stays 1-2 % below
# LQR; preview LQR gains 9 % of passive's return more than LQR (class A validation roads).
task: TowSlipOutActive-v0
policy: BoundedMeanPolicy
n_envs: 16
total_timesteps: 2000000
eval_freq: 100000
eval_episodes: 32
eval_envs: 32
checkpoint_freq: 250000
hyperparams:
  n_steps: 512
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: lin_1e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -2.0
    ortho_init: true
residual:
  base: preview_lqr
  scale: 0.2
  channels: [active_force]  # the clamp stays at LQR's nominal setting: noise on it only costs
