site_name: redgraf-env
site_description: Learnable Byzantine attackers against REDGRAF resilient distributed optimisation
repo_url: https://github.com/redgraf-env/redgraf-env
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - pymdownx.superfences
  - toc:
      permalink: true
hooks:
  - scripts/mkdocs_hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.docs-api]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Guides:
      - The model: model.md
      - Your own instance: instances.md
      - Experiments from Python: python.md
      - Environments: environments.md
      - Attacks: attacks.md
      - Training: training.md
      - The stress test: stress.md
      - Benchmark: benchmark.md
      - Beyond the paper: beyond.md
      - Trust and failure: trust.md
      - Reproduction: reproduction.md
      - Speed: speed.md
      - Other RL libraries: interop.md
      - Layout: layout.md
  - Science:
      - Stress-test science: stress_science.md
      - The exact worst case: worstcase.md
      - The certified bound: certify.md
  - Results:
      - results/index.md
      - Expected cost: results/costs.md
      - Stress test (quick): results/stress_quick.md
      - "Stress test (quick, 5 seeds)": results/stress_quick_seeds.md
      - Benchmark (quick): results/benchmark_quick.md
      - "Benchmark: PPO on v2": results/benchmark_ppo.md
      - "Benchmark: SAC, TD3 on paper v2": results/benchmark_offpolicy.md
      - "Benchmark: the small tasks": results/benchmark_small.md
      - "Benchmark: tuned PPO on the small tasks": results/benchmark_small_tuned.md
      - Tasks: results/tasks.md
      - Reproduction: results/reproduce.md
      - Certified brackets: results/certify_brackets.md
      - Worst-case scaling: results/worstcase_scaling.md
      - Every attack against the worst case: results/worstcase_optimality.md
      - Worst-case scaling, SDFD: results/worstcase_scaling_sdfd.md
      - Every attack against the worst case, SDFD: results/worstcase_optimality_sdfd.md
      - The tightness frontier: results/frontier.md
      - "The tightness frontier, alpha 0.03 and 0.3": results/frontier_steps.md
      - Speed: results/speed.md
      - Speed of the environments: results/speed_env.md
  - API reference:
      - reference/index.md
      - Operations: reference/operations.md
      - Simulator: reference/simulator.md
      - Theory: reference/theory.md
      - Evaluation: reference/evaluation.md
      - The game: reference/game.md
      - Views and tasks: reference/views.md
      - Attacks: reference/attacks.md
      - Experiments: reference/experiments.md
      - Reporting: reference/reporting.md
