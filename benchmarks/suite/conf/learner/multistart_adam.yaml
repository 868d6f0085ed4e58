# K networks per output (the maximum hidden layers, that output alone), trained together by
# full-batch Adam in one batched computation; each output predicted by the best of its K
# on the training pairs (benchmarks.suite.peers.MultiStartAdam). One Adam step per learn
# on a fixed memory and on a stream budgeted in time.
name: multistart_adam
starts: 8
learning_rate: 0.01
