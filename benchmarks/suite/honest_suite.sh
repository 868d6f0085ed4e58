#!/usr/bin/env bash
# The honest suite (docs/experiments/honest_suite.md): PBGA at its defaults beside every
# learner tuned by Optuna with the same budget on the tasks' validation pairs, each task
# left out of the choice in turn and run on its test pairs with held-out seeds.
#
#   bash benchmarks/suite/honest_suite.sh                                 # the full budget
#   BUDGET=2.0 TRIALS=5 STARTUP=5 TUNE_SEEDS='[0]' HELD_OUT='1 2 3 4 5' \
#       bash benchmarks/suite/honest_suite.sh                             # a reduced one
#   CLOCK=cpu bash benchmarks/suite/honest_suite.sh                       # budgets in CPU time
#
# Every job runs on one torch thread, one after the other. The tables:
# benchmarks/results/honest_suite/suite.md; each learner's choices: tune.md beside its jobs.
set -euo pipefail
BUDGET=${BUDGET:-20.0}                # learning time (s) of every run, tuning and test
CLOCK=${CLOCK:-wall}                  # what BUDGET counts: wall, or cpu (the learning thread's CPU time)
TRIALS=${TRIALS:-40}                  # Optuna trials of every learner
STARTUP=${STARTUP:-10}                # of which drawn at random before TPE
TUNE_SEEDS=${TUNE_SEEDS:-'[0,1]'}     # the seeds of the tuning trials
HELD_OUT=${HELD_OUT:-'3 4 5 6 7'}     # the seeds of the reported runs, apart from those
POPULATION=${POPULATION:-200}
LEARNERS=${LEARNERS:-'pbga snes cmaes adam multistart_adam'}
OUT=${OUT:-benchmarks/results/honest_suite}
PYTHON=${PYTHON:-python}
# The fixed memories run and tuned on (each left out of the choice in turn).
TASKS=${TASKS:-disjoint_6x3,overlapping_6x4,shared_4x4,same_inputs_2x2,disjoint_16x8,hermes_random,hermes_hand,pioneer_random,pioneer_hand}

$PYTHON -m benchmarks.suite -m task=$TASKS learner=pbga "seed=${HELD_OUT// /,}" "budgets=[$BUDGET]" \
    clock=$CLOCK population=$POPULATION tensorboard=false hydra.sweep.dir=$OUT/jobs/pbga_defaults
for learner in $LEARNERS; do
    $PYTHON -m benchmarks.suite -m hparams_search=${learner}_optuna "tasks=[$TASKS]" "budgets=[$BUDGET]" "seeds=$TUNE_SEEDS" \
        clock=$CLOCK population=$POPULATION hydra.sweeper.n_trials=$TRIALS hydra.sweeper.sampler.n_startup_trials=$STARTUP \
        hydra.sweep.dir=$OUT/trials/$learner
    # shellcheck disable=SC2086
    $PYTHON -m benchmarks.suite.tune_report $OUT/trials/$learner --seeds $HELD_OUT --out $OUT/jobs/${learner}_tuned
done
$PYTHON -m benchmarks.suite.report $OUT/jobs --out $OUT
