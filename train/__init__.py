"""Command-line jobs: reproduction, benchmarks, training and stress tests (installed as ``redgraf_env.train``)."""
