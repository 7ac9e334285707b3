"""Attack policies (installed as ``redgraf_env.agents``)."""
