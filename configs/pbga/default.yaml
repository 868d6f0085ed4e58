# Settings of every PBGA engine of a task (the MDB's world, internal and strategy models;
# the replay's PBGA and fixed-topology GA, which configs/task/replay.yaml resizes): the
# fields, defaults and ranges of pbga_torch.PBGAConfig, registered by pbga_torch.tasks.settings as
# pbga/base (`pbga --cfg job` prints them all).
defaults:
  - base
  - _self_
# The app's tasks keep the operator settings they were developed and measured with (the
# MDB's tables in the README, the replay study); PBGAConfig's own defaults were since tuned
# on the world-model suite (README "Tuned defaults"); on the MDB's obstacle task those gave
# a mean success of 0.38 against 0.48 with these (seeds 0-4, docs/studies.md section 5).
crossover_rate: 0.1
mutation_rate: 0.1
mutation_scale: 0.5
mutation_adaptation: 0.0
promoter_mutation_rate: 0.01
tournament_size: 2
# Evolution alone: gradient refinement, on in PBGAConfig since the suite chose it, fits the
# MDB's and the replay's small online memories rather than the world (MDB obstacle task:
# mean success 0.21 against 0.45; replay at stride 1: 0.00444 against 0.00397; README
# "Where it stands"). `pbga pbga.refinement_steps=30` switches it on.
refinement_steps: 0
