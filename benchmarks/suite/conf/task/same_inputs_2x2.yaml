# The smallest task: two outputs of the same two inputs through different functions
# (a product and a wave).
kind: synthetic
name: same_inputs_2x2
family: overlapping
n_inputs: 2
n_outputs: 2
inputs_per_output: 2
stride: 0
hidden: [8, 8]
n_train: 512
n_valid: 512
n_test: 2048
data_seed: 4
