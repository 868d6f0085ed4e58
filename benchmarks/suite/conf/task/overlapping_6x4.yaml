# Four outputs on sliding windows of three inputs (output k reads x_k, x_k+1, x_k+2):
# neighbouring outputs share two of their inputs.
kind: synthetic
name: overlapping_6x4
family: overlapping
n_inputs: 6
n_outputs: 4
inputs_per_output: 3
stride: 1
hidden: [8, 8]
n_train: 512
n_valid: 512
n_test: 2048
data_seed: 2
