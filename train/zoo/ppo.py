"""rl_zoo3's PPO hyperparameters for every task: ``-conf redgraf_env.train.zoo.ppo`` (``redgraf_env.train.zoo``)."""

from redgraf_env.train.zoo import zoo_hyperparams

hyperparams = zoo_hyperparams("ppo")
