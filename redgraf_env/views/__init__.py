"""Views of the attack game (``redgraf_env.game``), one module per framework, each a thin layer that translates
spaces, seeds and infos:

| view | module | one env is |
|---|---|---|
| PettingZoo ``ParallelEnv`` | ``pettingzoo_env.ParallelAttackEnv`` | one network, one agent per Byzantine node |
| Gymnasium ``Env`` | ``gymnasium_env.JointAttackEnv`` | one network, one policy sending every agent's messages |
| Gymnasium ``VectorEnv`` | ``gymnasium_env.AttackVectorEnv`` | B networks advanced as one batch |
| SB3 ``VecEnv`` | ``sb3_vec_env.AttackVecEnv`` | B networks (``joint``) or B x A agents (``shared``), one batch |
"""
