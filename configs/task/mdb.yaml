# @package _global_
# The Darwinist loop: learn world and internal models online on a robot and act on them
# (pbga_torch/tasks/mdb.py, docs/mdb.md). It brings the robot and mdb groups.
defaults:
  - /robot: hermes
  - /mdb: default
  - _self_

task:
  name: mdb
  # Names the run folder: outputs/mdb/<robot>/<time>.
  subject: ${robot.name}
