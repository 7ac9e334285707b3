"""rl_zoo3's SAC hyperparameters for every task: ``-conf redgraf_env.train.zoo.sac`` (``redgraf_env.train.zoo``)."""

from redgraf_env.train.zoo import zoo_hyperparams

hyperparams = zoo_hyperparams("sac")
