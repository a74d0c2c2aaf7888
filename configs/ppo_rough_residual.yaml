# PPO on TowSlipOutRough-v0 as a residual on preview LQR (agents.residual): the env's active force
# is preview LQR's plus the policy's correction, so training starts from the optimal linear
# controller with preview and learns what its nominal linear model gets wrong (lift-off on class C,
# the randomised mass, CG and tyres). configs/ppo_rough.yaml (the policy alone, MlpPolicy, 3M
# steps) peaked at +8.4 % over passive on the validation roads at 2.7M steps and swung between
# +3 and +8 % from 1.5M on.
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
  scale: 0.3
  channels: [active_force]
