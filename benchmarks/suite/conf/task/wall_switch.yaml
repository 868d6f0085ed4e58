# The wall-following log at a stride of 5 rows whose world changes mid-way: from pair 500
# on the sensor ring is rewired (front <-> back, left <-> right, in the inputs and the
# targets alike), so the map from (sensors, command) to the next sensors is another one.
# Scored prequentially as wall_stride5; the results also split at the switch.
kind: stream
name: wall_switch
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
switch_at: 500
switch_permutation: [3, 2, 1, 0]
curve_every: 10
# The learning time per pair of every learner, as wall_stride5.
seconds_per_pair: 0.05
