# PPO on TowSlipOutRough-v0 (tow_env.tasks): the active set on classes A-C drawn per episode, two
# random events, a speed profile and domain randomisation; the task's own road preview.
# Otherwise configs/ppo_active.yaml's settings.
task: TowSlipOutRough-v0
policy: MlpPolicy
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
