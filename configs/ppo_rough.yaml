# PPO on TowSlipOutRough-v0 (tow_env.tasks): the active set on classes A-C drawn per episode, two
# random events, a speed profile and domain randomisation; the task's own road preview plus the
# full model state (full_state: what LQR observes).
# History (validation return over passive on the EvalCallback's episodes, 2026-12-16):
# - run 1 (MlpPolicy, sensors + preview, 16 envs x 512 steps, batch 1024, log_std -1): +8.9 % at
#   0.8M, then swinging +3 to +9 % to 2.8M; 4.3 % [1.2, 7.5] on 120 other validation episodes,
#   below LQR (+8.1 % there).
# - residual runs on LQR and preview LQR (configs/ppo_rough_residual.yaml's comments): never
#   clearly above their base.
# - this file (run 2, trained as /work/trials/t2.yaml with these settings): 64 envs x 256 steps
#   (16,384 steps per update, four times run 1's), batch 4096, the full state: rose steadily from
#   +1.6 % at 0.4M to +10.2 % at 4.0M (LQR on those episodes: +5.9 %), no drift.
task: TowSlipOutRough-v0
policy: MlpPolicy
n_envs: 64
total_timesteps: 5000000
eval_freq: 400000
eval_episodes: 96
eval_envs: 32
checkpoint_freq: 400000
hyperparams:
  n_steps: 256
  batch_size: 4096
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
  full_state: true
