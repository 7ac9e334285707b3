# Tuned by `redgraf tune --task RVO-fresh-v1 --algo sac`: study RVO-fresh-v1-sac, 5 complete trials of 20,000 steps; best trial 2, last callback evaluation 0.2944.
# No env section: the task freezes it (use with `redgraf train --task` or `redgraf benchmark --tuned`).
algo: sac
n_envs: 16
mode: shared
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
  gamma: 0.99
hyperparams:
  learning_rate: 8.17147891511587e-05
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 128
  gamma: 0.995
  tau: 0.005
  train_freq: 1
  gradient_steps: 2
  policy_kwargs:
    net_arch:
    - 64
    - 64
  actor_init: zero
  ent_coef: auto
eval:
  freq: 10000
  episodes: 4
  steps: 150
checkpoint_freq: 10000
