site_name: pbga_torch
site_description: The statistically neutral Promoter Based Genetic Algorithm and the Multilevel Darwinist Brain in PyTorch, for MuJoCo robots
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      primary: indigo
      toggle:
        icon: material/brightness-4
        name: Light mode

# The screenshot script is kept beside its picture, and the build's hooks beside the
# pages; neither is published.
exclude_docs: |
  *.sh
  hooks/

hooks:
  - docs/hooks/sphinx_roles.py

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
  # The changelog page includes CHANGELOG.md from the repository root.
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            # Some Args entries name several parameters at once ("device, dtype: ..."), and
            # the types are in the signatures, not repeated in the docstrings.
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_root_heading: false
            show_root_toc_entry: false
            show_source: false
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            heading_level: 2
            merge_init_into_class: true

nav:
  - Home: index.md
  - Getting started: getting_started.md
  - User guide:
      - The engine and its settings: guide/engine.md
      - World models and export: guide/world_models.md
      - Online world models: guide/online.md
      - The Multilevel Darwinist Brain: guide/mdb.md
      - Robots and baselines: guide/robots.md
      - "The app: configs, sweeps, launchers": guide/app.md
      - Checkpoints and resume: guide/checkpoints.md
      - Replay of real logs: guide/replay.md
      - TensorBoard: guide/tensorboard.md
      - Development: guide/development.md
  - API reference:
      - reference/index.md
      - pbga_torch: reference/pbga_torch.md
      - pbga_torch.core: reference/core.md
      - pbga_torch.mdb: reference/mdb.md
      - pbga_torch.envs: reference/envs.md
      - pbga_torch.data: reference/data.md
      - pbga_torch.tracking: reference/tracking.md
      - pbga_torch.tasks: reference/tasks.md
  - Experiments:
      - experiments/index.md
      - Neutrality: experiments/neutrality.md
      - The world-model task suite: experiments/task_suite.md
      - "The suite, tuned on validation": experiments/honest_suite.md
      - Screening and the refined set: experiments/screening.md
      - Replay of a real log: experiments/replay.md
      - Online world models: experiments/online_world_model.md
      - Validation share: experiments/validation_share.md
      - Dynamic fitness: experiments/dynamic_fitness.md
      - Per-output selection: experiments/selection.md
      - A world that changes: experiments/world_change.md
      - The MDB on the robots: experiments/mdb_robots.md
      - Sensing and satisfaction: experiments/mdb_sensing.md
      - The MDB that foresees: experiments/mdb_foresight.md
      - "The MDB's online world model": experiments/mdb_online_world_model.md
      - "The MDB's diagnoses":
          - experiments/mdb_diagnoses.md
          - The oracle: experiments/mdb_oracle.md
          - The rollout horizon: experiments/mdb_horizon.md
          - Surprise rules: experiments/mdb_surprise_rules.md
          - The memory's floor: experiments/mdb_memory_floor.md
          - The strategies' ceiling: experiments/mdb_strategy_ceiling.md
          - Variants not kept: experiments/mdb_variants.md
      - Speed: experiments/speed.md
      - Reliability: experiments/reliability.md
      - Kills during the final writes: experiments/kill_soak.md
  - Changelog: changelog.md
