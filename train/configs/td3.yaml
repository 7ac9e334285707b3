# TD3 on the native AttackVecEnv (rl-zoo style). Every key can be overridden with `redgraf train --set key=value`.
algo: td3
n_envs: 16
mode: shared
normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
env:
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
  learning_rate: 1.0e-3
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 2
  action_noise_std: 0.2
  policy_kwargs: {net_arch: [64, 64]}
eval: {freq: 10000, episodes: 4, steps: 150}
checkpoint_freq: 10000
