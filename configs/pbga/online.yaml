# Settings of every PBGA engine of a task (the MDB's world, internal and strategy models;
# the replay's PBGA and fixed-topology GA, which configs/task/replay.yaml resizes): the
# fields, defaults and ranges of pbga_torch.PBGAConfig, registered by pbga_torch.tasks.settings as
# pbga/base (`pbga --cfg job` prints them all).
#
# The online set, the app's default (PBGAConfig.online()): world models learnt while the
# memory changes under them. Evolution alone, with the rates the MDB and the replay were
# developed with; gradient refinement fits a small online memory closely rather than the
# world it samples (`pbga pbga.refinement_steps=30` switches it on). `pbga=offline` gives
# PBGAConfig's own defaults, tuned for a fixed memory (docs/experiments/task_suite.md).
defaults:
  - base
  - _self_
crossover_rate: 0.1
mutation_rate: 0.1
mutation_scale: 0.5
mutation_adaptation: 0.0
promoter_mutation_rate: 0.01
tournament_size: 2
refinement_steps: 0
