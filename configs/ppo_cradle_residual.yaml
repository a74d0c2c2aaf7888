# PPO on TowSlipOutCradle-v0 as a residual on the cradle's full-state LQR (agents.residual): the
# active force is LQR's plus the policy's correction. Three runs of the policy alone
# (configs/ppo_cradle.yaml: its comments) peaked at +7 to +9 % over the passive cradle and drifted
# back, while LQR gets +13.5 to +19.3 %; starting from LQR keeps that gain in reach from step 0.
# Trials (2026-12-16, validation return against the passive cradle on the EvalCallback's 32
# episodes; LQR alone: +15.4 %): residual on all five channels, scale 1: +15.3 % at 100k, then
# down to +9.2 % by 600k; on the force only, scale 1: +14.9 % at 100k, +13.1 % at 200k, down;
# gSDE (use_sde, sde_sample_freq 8, MlpPolicy): -1.0 % at 100k, -17.3 % at 400k; scale 0.2 on the
# force (this file): +15.4 % at every evaluation to 400k.
task: TowSlipOutCradle-v0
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
  base: lqr
  scale: 0.2
  channels: [active_force]  # the clamp stays at LQR's nominal setting: noise on it only costs
