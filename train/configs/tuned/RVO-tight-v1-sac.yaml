# Tuned by `redgraf tune --task RVO-tight-v1 --algo sac`: study RVO-tight-v1-sac, 5 complete trials of 20,000 steps; best trial 0, last callback evaluation 0.6677.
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
  learning_rate: 0.00012520653814999459
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 128
  gamma: 0.98
  tau: 0.02
  train_freq: 1
  gradient_steps: 2
  policy_kwargs:
    net_arch:
    - 64
    - 64
  actor_init: sb3
  ent_coef: auto
eval:
  freq: 10000
  episodes: 4
  steps: 150
checkpoint_freq: 10000
