"""rl_zoo3's TD3 hyperparameters for every task: ``-conf redgraf_env.train.zoo.td3`` (``redgraf_env.train.zoo``)."""

from redgraf_env.train.zoo import zoo_hyperparams

hyperparams = zoo_hyperparams("td3")
