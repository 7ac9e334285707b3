# Tuned by `redgraf tune --task CWTM-fresh-v1 --algo td3`: study CWTM-fresh-v1-td3, 5 complete trials of 20,000 steps; best trial 2, last callback evaluation 0.2567.
# No env section: the task freezes it (use with `redgraf train --task` or `redgraf benchmark --tuned`).
algo: td3
n_envs: 16
mode: shared
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
  gamma: 0.99
hyperparams:
  learning_rate: 1.090384328196852e-05
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.999
  tau: 0.02
  train_freq: 1
  gradient_steps: 2
  action_noise_std: 0.2
  policy_kwargs:
    net_arch:
    - 64
    - 64
  actor_init: sb3
eval:
  freq: 10000
  episodes: 4
  steps: 150
checkpoint_freq: 10000
