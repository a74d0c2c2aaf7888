# PPO on the "active" action set with the sprung cradle (env kwarg cradle: true), otherwise as configs/ppo_active.yaml.
# Not tuned yet: a first run with this file (2026-12-15) peaked at 100k steps at a validation return
# of -534 (32 validation episodes; the passive cradle: -586, +9 %), then drifted back to -580 by
# 1M steps, where it was stopped. No cradle policy is shipped; LQR (agents/lqr.py) is the reference.
action_set: active
policy: MlpPolicy   # SB3 default; BoundedMeanPolicy plateaued lower here (agents/policies/README.md), the EvalCallback best/ avoids the late saturation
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
    log_std_init: -1.0
    ortho_init: true
env_kwargs:
  preview_points: 10
  preview_distance: 5.0
  cradle: true
