# The real wall-following log (pbga_torch/data/wall-following, read as by `pbga task=replay`)
# at a stride of 5 log rows per pair (about 0.55 s), scored prequentially: each pair
# is predicted before it is stored in the 200-pair memory and learnt from. The budget is
# the learning time per pair, the same for every learner (seconds_per_pair), so that a
# generation with gradient refinement costs what it takes; seconds_per_pair=null gives
# 3 generations a pair instead (the others: as many sample-evaluations).
kind: stream
name: wall_stride5
replay:
  stream:
    path: wall-following/sensor_readings_4.data
  stride: 5
  start: 0
  pairs: 1000
  memory_capacity: 200
  memory_policy: fifo
  hidden: [8, 8]
  generations_per_pair: 3
curve_every: 10
seconds_per_pair: 0.05
