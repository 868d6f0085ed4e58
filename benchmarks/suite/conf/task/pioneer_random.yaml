# Pioneer 2 (configs/robot/pioneer.yaml): (4 virtual sonar sensors, linear and angular speed) -> the next four,
# driven by uniform random unit actions. Recorded into benchmarks/suite/data/pioneer_random.npz by
# `python -m benchmarks.suite.record pioneer_random`; the validation and test episodes start from their own seeds.
kind: recorded
name: pioneer_random
robot: pioneer
policy: random
max_steps: 100
train_pairs: 1000
valid_pairs: 1000
test_pairs: 1000
train_seed: 1
valid_seed: 3
test_seed: 2
hidden: [8, 8]
