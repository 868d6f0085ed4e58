"""The world-model task suite: learners of multi-output world models side by side on a
fixed set of tasks, under equal learning-time budgets, in one process each.

    python -m benchmarks.suite task=shared_4x4 learner=pbga seed=0       # one job
    python -m benchmarks.suite -m task=disjoint_6x3,hermes_hand,wall_stride5 \\
        learner=pbga,fixed_ga,snes,cmaes,ga,adam,least_squares,persistence seed=0,1,2 \\
        hydra/launcher=joblib hydra.launcher.n_jobs=1                   # a sweep
    python -m benchmarks.suite.report multirun/suite/<time>             # -> benchmarks/results/suite/
    python -m benchmarks.suite -m hparams_search=snes_optuna            # Optuna tunes a learner on
                                                   # validation pairs (pbga, snes, cmaes, adam, multistart_adam)
    python -m benchmarks.suite.tune_report multirun/suite_tune/snes/<time> --seeds 3 4 5 6 7
                                                   # each task left out: its test pairs, held-out seeds
    python -m benchmarks.suite.record                                   # re-record the robot tasks

Every fixed memory has training, validation and test pairs: learners learn from the
training pairs, tuning reads the validation pairs, the tables report the test pairs.

- :mod:`~benchmarks.suite.tasks`: the tasks (``conf/task/``, one file each);
- :mod:`~benchmarks.suite.peers`: the learners (``conf/learner/``);
- :mod:`~benchmarks.suite.measure`: the validation and test errors against learning time;
- :mod:`~benchmarks.suite.app`: the Hydra job; :mod:`~benchmarks.suite.report`: the tables
  and figures of a sweep; :mod:`~benchmarks.suite.tune_report`: a learner's Optuna sweep,
  each task left out of the choice in turn and run on held-out seeds; :mod:`~benchmarks.suite.record`: the
  robot tasks' data files.

Every file the reports write carries its provenance (commit, date, machine:
:mod:`benchmarks.report`), and so does each job's ``result.json``.

The EvoTorch peers and the Optuna sweeper need ``pip install -e ".[bench]"``.
"""
