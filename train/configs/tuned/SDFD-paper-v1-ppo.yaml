# Tuned by `redgraf tune --task SDFD-paper-v1 --algo ppo`: study SDFD-paper-v1-ppo, 8 complete trials of 20,000 steps; best trial 2, last callback evaluation 0.4636.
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
  learning_rate: 0.000167568138614885
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.3
  use_sde: true
  sde_sample_freq: -1
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -2.74488797312993
eval:
  freq: 10000
  episodes: 4
  steps: 150
checkpoint_freq: 10000
