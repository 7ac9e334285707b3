# Tuned by `redgraf tune --task CWTM-small-v2 --algo ppo`: study CWTM-small-v2-ppo, 4 complete trials of 200,000 steps; best trial 3, last callback evaluation 1.16.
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
  learning_rate: 0.00021554275565447502
  n_steps: 128
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.9
  ent_coef: 0.0
  clip_range: 0.3
  use_sde: false
  sde_sample_freq: -1
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -2.07818707334759
  actor_init: zero
eval:
  freq: 10000
  episodes: 4
  steps: 150
checkpoint_freq: 10000
