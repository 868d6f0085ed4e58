# The widest task: eight outputs, each a function of its own two of sixteen inputs. The
# maximum network is 16-16-16-8, so one network of it has two hidden units per output.
kind: synthetic
name: disjoint_16x8
family: disjoint
n_inputs: 16
n_outputs: 8
inputs_per_output: 2
hidden: [16, 16]
n_train: 1024
n_valid: 512
n_test: 2048
data_seed: 5
