# PPO on TowSlipOutCradle-v0 (tow_env.tasks): the active force across the sprung cradle.
# Against the first cradle run (configs/ppo_active.yaml's settings on the cradle, 2026-12-15: it
# peaked at +9 % over the passive cradle at 100k steps and drifted back to +1 % by 1M), two
# changes: the full model state in the observation (full-state LQR, the reference, has it), and
# exploration noise e^-2 = 0.14 of the action range at the start instead of e^-1 = 0.37 (the
# drift pointed at exploration noise on the light cradle DOF).
# Run 2 (those two changes, MlpPolicy, 2026-12-16): peaked at +7.2 % over the passive cradle at
# 300k steps (validation return -544 vs -586) and drifted back to +1.5 % by 1.9M, where it was
# stopped: the same drift. Run 3, this file: the Gaussian mean bounded by tanh
# (BoundedMeanPolicy, agents.ppo), so that the mean cannot drift past the action bounds, where
# clipping makes the deterministic policy bang-bang while the noisy one looks fine.
# Run 3 (this file): +7.3 % at 300k-400k, then down to +5.1 % by 900k, where a machine restart
# stopped it: the same drift with the mean bounded. Shipped as agents/policies/ppo_cradle (best/
# at 400k). What kept LQR's gain instead: configs/ppo_cradle_residual.yaml.
task: TowSlipOutCradle-v0
policy: BoundedMeanPolicy
n_envs: 16
total_timesteps: 3000000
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
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -2.0
    ortho_init: true
env_kwargs:
  full_state: true
