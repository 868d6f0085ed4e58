# @package _global_
# Optuna tunes full-batch Adam's learning rate over the suite as conf/hparams_search/pbga_optuna.yaml
# tunes PBGA's (its comments say how a trial is scored):
#
#   python -m benchmarks.suite -m hparams_search=adam_optuna
#
# Every learner's sweep (pbga_optuna, snes_optuna, cmaes_optuna, adam_optuna,
# multistart_adam_optuna) has the same budget: the same trials, sampler, tasks, training
# seeds and learning time. Each trial returns the error on the tasks' validation pairs
# (benchmarks.suite.app.objective), never on their test pairs; `python -m
# benchmarks.suite.tune_report` chooses with each task left out in turn and reports the
# chosen settings on the left-out task's test pairs, on held-out seeds.
defaults:
  - override /task: null
  - override /learner: adam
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
    study_name: adam_suite
    storage: null
    n_trials: 40
    n_jobs: 1
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 0
      n_startup_trials: 10
    params:
      learner.learning_rate: tag(log, interval(0.0001, 0.3))
