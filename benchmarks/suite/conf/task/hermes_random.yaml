# Hermes II with obstacles (configs/robot/hermes.yaml): (distance, angle, IR left, front, right, turn) -> the next five,
# driven by uniform random unit actions. Recorded into benchmarks/suite/data/hermes_random.npz by
# `python -m benchmarks.suite.record hermes_random`; the validation and test episodes start from their own seeds.
kind: recorded
name: hermes_random
robot: hermes
policy: random
max_steps: 100
train_pairs: 1000
valid_pairs: 1000
test_pairs: 1000
train_seed: 1
valid_seed: 3
test_seed: 2
hidden: [8, 8]
