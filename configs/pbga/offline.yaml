# The offline set (PBGAConfig.offline(), PBGAConfig's own defaults): fitting a world model
# to a fixed memory, with the operator rates tuned on the world-model task suite and
# gradient refinement on (docs/experiments/task_suite.md). The fields, defaults and ranges
# are pbga_torch.PBGAConfig's, registered by pbga_torch.tasks.settings as pbga/base.
defaults:
  - base
  - _self_
