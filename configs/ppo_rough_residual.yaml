# PPO on TowSlipOutRough-v0 as a residual on LQR (agents.residual): the env's active force
# is LQR's plus the policy's correction, so training starts from the optimal linear state
# feedback and learns what its nominal linear model gets wrong (lift-off on class C,
# the randomised mass, CG and tyres). Run 1 of configs/ppo_rough.yaml (the policy alone, MlpPolicy, 3M
# steps, stopped by a machine restart at 2.8M) peaked at +8.9 % over passive on the validation
# roads at 700-800k steps (shipped as ppo_rough until run 2 replaced it) and swung between +3 and +9 % after.
# Trials on LQR's and preview LQR's base (2026-12-16, validation return against passive on the
# EvalCallback's episodes, noisy: +-3 % between neighbouring evaluations): preview LQR, scale 0.3,
# lr 1e-4: +1.5 to +10.3 % over 500k; preview LQR, scale 1, lr 3e-4: +4.5 to +8.5 %; LQR (alone
# +5.0 % on these 64 episodes), scale 0.3, lr 1e-4: +3.9 to +4.3 % over 600k; LQR, scale 1, lr
# 3e-4 (this file, shipped as agents/policies/ppo_rough_residual): +6.8 % at 200k (best), +3.5 %
# at 800k, +6.8 % at 1M, stopped there.
task: TowSlipOutRough-v0
policy: BoundedMeanPolicy
n_envs: 16
total_timesteps: 2000000
eval_freq: 200000
eval_episodes: 64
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
residual:
  base: lqr
  scale: 1.0
  channels: [active_force]
