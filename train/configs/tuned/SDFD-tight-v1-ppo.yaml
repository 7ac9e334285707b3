# Tuned by `redgraf tune --task SDFD-tight-v1 --algo ppo`: study SDFD-tight-v1-ppo, 6 complete trials of 200,000 steps; best trial 3, last callback evaluation 0.3031.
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
  learning_rate: 5.236194873419148e-05
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.9
  ent_coef: 0.0
  clip_range: 0.1
  use_sde: true
  sde_sample_freq: -1
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -2.388936019995993
  actor_init: sb3
eval:
  freq: 10000
  episodes: 4
  steps: 150
checkpoint_freq: 10000
