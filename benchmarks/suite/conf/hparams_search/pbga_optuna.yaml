# @package _global_
# Optuna tunes PBGA's operators over the suite (hydra-optuna-sweeper, the bench extra):
#
#   python -m benchmarks.suite -m hparams_search=pbga_optuna
#
# Each trial is one job: the learner on every task of `tasks` with every seed of `seeds`
# (the training seeds), one after the other, for `budgets`; it returns the geometric mean
# over the tasks of the seeds' mean validation error at the largest budget, which the
# sweeper minimises. Change the scale on the command line (hydra.sweeper.n_trials=100
# 'budgets=[20.0]' 'seeds=[0,1,2]'), the same for every learner. A task's error can move
# more between seeds than between good settings (docs/experiments/task_suite.md), so a
# tune that is to choose defaults needs more training seeds ('seeds=[0,1,2,3]').
#
# Every learner's sweep (pbga_optuna, snes_optuna, cmaes_optuna, adam_optuna,
# multistart_adam_optuna) has the same budget: the same trials, sampler, tasks, training
# seeds and learning time. Each trial returns the error on the tasks' validation pairs
# (benchmarks.suite.app.objective), never on their test pairs; `python -m
# benchmarks.suite.tune_report` chooses with each task left out in turn and reports the
# chosen settings on the left-out task's test pairs, on held-out seeds.
defaults:
  - override /task: null
  - override /learner: pbga
  - override /hydra/sweeper: optuna

budgets: [5.0]
seeds: [0, 1]
tensorboard: false
tasks:
  - disjoint_6x3
  - overlapping_6x4
  - shared_4x4
  - same_inputs_2x2
  - disjoint_16x8
  - hermes_random
  - hermes_hand
  - pioneer_random
  - pioneer_hand

hydra:
  hydra_logging:
    loggers:
      # Optuna's database layer (alembic) reports each of its plugins at INFO level.
      alembic:
        level: WARNING
  sweep:
    dir: multirun/suite_tune/${learner.name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: trial_${hydra.job.num}
  sweeper:
    direction: minimize
    study_name: pbga_suite
    storage: null
    n_trials: 40
    n_jobs: 1
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 0
      n_startup_trials: 10
    # PBGAConfig fields (learner.config.*, see conf/learner/pbga.yaml; "+" adds those it
    # does not list).
    params:
      learner.config.mutation_rate: interval(0.01, 0.5)
      learner.config.mutation_scale: tag(log, interval(0.02, 2.0))
      learner.config.init_scale: interval(0.5, 4.0)
      learner.config.crossover_rate: interval(0.0, 1.0)
      learner.config.promoter_mutation_rate: tag(log, interval(0.001, 0.1))
      learner.config.tournament_size: range(1, 8)
      learner.config.mutation_adaptation: interval(0.0, 0.5)
      +learner.config.refinement_steps: range(0, 60)
      +learner.config.refinement_rate: tag(log, interval(0.001, 0.1))
