# PPO on the native AttackVecEnv (rl-zoo style). Every key can be overridden with `redgraf train --set key=value`.
algo: ppo
n_envs: 16
mode: shared          # one env per Byzantine node, parameters shared; "joint" = one env per network
normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
env:                  # redgraf_env.game.EnvOptions
  horizon: 100
  warm_start: 100
  reward: max           # the quantity the evaluation ranks by: max_i ||x_i - x*||
  action_mode: residual # a push over the strongest formula attack; zero (and the dead zone) is that attack
  base_attack: auto     # the RESIDUAL_BASES attack scoring best on this instance (recorded in config.yaml)
  scale: 0.2            # a push of at most 10% of the receiver's honest range
  weights: random
  observation: omniscient
  per_receiver: false   # one message per agent and channel: 4 numbers to learn instead of 4 per receiver
hyperparams:
  learning_rate: 3.0e-4
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.9
  ent_coef: 0.0
  clip_range: 0.2
  use_sde: true         # exploration noise fixed over a rollout: a sustained push, whose effect builds up slowly
  sde_sample_freq: -1
  policy_kwargs: {net_arch: [64, 64], log_std_init: -2.0}   # noise mostly inside the residual's dead zone
eval: {freq: 10000, episodes: 4, steps: 150}
checkpoint_freq: 10000
