# The world-model task suite (benchmarks/suite): one learner on one task with one seed,
# its held-out error against its learning time. `python -m benchmarks.suite --cfg job`
# prints every setting; benchmarks/suite/__init__.py has the commands.
defaults:
  - task: disjoint_6x3
  - learner: pbga
  - _self_
  # hparams_search=pbga_optuna: Optuna tunes PBGAConfig over the tasks (conf/hparams_search/).
  - hparams_search: null

# Seed of the learner (the tasks' data have their own, fixed in conf/task/).
seed: 0
# PBGA's population and every evolutionary peer's (the learner configs read it); on a
# stream it also sets the Adam steps of equal compute.
population: 200
# Learning times (s) that the tables report on a fixed memory; the run lasts the largest.
budgets: [5.0, 20.0, 60.0]
# The curve's sample times: from first_sample (s), samples_per_decade a decade, and the budgets.
first_sample: 0.01
samples_per_decade: 6
# torch intra-op threads: every learner on one core.
threads: 1
# The clock that the budgets and a stream's seconds_per_pair count: wall (elapsed learning
# time) or cpu (the learning thread's CPU time, unstretched by other work on a loaded
# machine; needs threads 1).
clock: wall
tensorboard: true
# A list of task names run one after the other in this job (the objective of
# conf/hparams_search/pbga_optuna.yaml); null: the task group's one.
tasks: null
# A list of learner seeds run one after the other on every task of this job (the Optuna
# sweep's training seeds, averaged per task by the objective); null: `seed` alone.
seeds: null

hydra:
  job:
    name: suite
  run:
    dir: outputs/suite/${oc.select:task.name,tasks}/${learner.name}/seed${seed}_${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/suite/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${oc.select:task.name,tasks}_${learner.name}_seed${seed}
