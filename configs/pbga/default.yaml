# Settings of every PBGA engine of a task (the MDB's world, internal and strategy models;
# the replay's PBGA and fixed-topology GA, which configs/task/replay.yaml resizes): the
# fields, defaults and ranges of pbga_torch.PBGAConfig, registered by pbga_torch.tasks.settings as
# pbga/base (`pbga --cfg job` prints them all).
defaults:
  - base
  - _self_
