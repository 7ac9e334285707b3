# Tuned by `redgraf tune --task SDFD-small-v2 --algo ppo`: study SDFD-small-v2-ppo, 3 complete trials of 200,000 steps; best trial 1, last callback evaluation 1.023.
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
  learning_rate: 0.00012520653814999459
  n_steps: 128
  batch_size: 256
  n_epochs: 3
  gamma: 0.98
  gae_lambda: 0.8
  ent_coef: 0.0
  clip_range: 0.2
  use_sde: false
  sde_sample_freq: -1
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -1.0021035894581911
  actor_init: sb3
eval:
  freq: 10000
  episodes: 4
  steps: 150
checkpoint_freq: 10000
