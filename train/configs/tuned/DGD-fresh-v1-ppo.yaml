# Tuned by `redgraf tune --task DGD-fresh-v1 --algo ppo`: study DGD-fresh-v1-ppo, 3 complete trials of 200,000 steps; best trial 2, last callback evaluation 6105.
# No env section: the task freezes it (use with `redgraf train --task` or `redgraf benchmark --tuned`).
algo: ppo
n_envs: 16
mode: shared
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
  gamma: 0.99
hyperparams:
  learning_rate: 0.000906226347126195
  n_steps: 64
  batch_size: 256
  n_epochs: 5
  gamma: 0.98
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.3
  use_sde: true
  sde_sample_freq: -1
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -1.2954492522412915
  actor_init: sb3
eval:
  freq: 10000
  episodes: 4
  steps: 150
checkpoint_freq: 10000
