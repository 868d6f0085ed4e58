# Three outputs, each a function of its own two inputs (a product, a wave, a bump):
# one module per output is the natural split.
kind: synthetic
name: disjoint_6x3
family: disjoint
n_inputs: 6
n_outputs: 3
inputs_per_output: 2
hidden: [8, 8]
n_train: 512
n_valid: 512
n_test: 2048
data_seed: 1
