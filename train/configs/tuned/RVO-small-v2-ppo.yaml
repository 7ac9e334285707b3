# Tuned by `redgraf tune --task RVO-small-v2 --algo ppo`: study RVO-small-v2-ppo, 3 complete trials of 200,000 steps; best trial 0, last callback evaluation 1.029.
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
  learning_rate: 0.0003
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.9
  ent_coef: 0.0
  clip_range: 0.2
  use_sde: true
  sde_sample_freq: -1
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -2.0
  actor_init: sb3
eval:
  freq: 10000
  episodes: 4
  steps: 150
checkpoint_freq: 10000
