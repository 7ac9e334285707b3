# Tuned by `redgraf tune --task SDMMFD-tight-v1 --algo ppo`: study SDMMFD-tight-v1-ppo, 6 complete trials of 200,000 steps; best trial 4, last callback evaluation 0.326.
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
  learning_rate: 2.0794053992139293e-05
  n_steps: 128
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.9
  ent_coef: 0.0
  clip_range: 0.3
  use_sde: true
  sde_sample_freq: -1
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -2.70318070261439
  actor_init: zero
eval:
  freq: 10000
  episodes: 4
  steps: 150
checkpoint_freq: 10000
