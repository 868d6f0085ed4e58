# Four outputs, each its own squashing of one feature of all four inputs (a sine of
# their weighted mean): a single network that computes the feature once should win.
kind: synthetic
name: shared_4x4
family: shared
n_inputs: 4
n_outputs: 4
hidden: [8, 8]
n_train: 512
n_valid: 512
n_test: 2048
data_seed: 3
