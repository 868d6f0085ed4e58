# The offline set (PBGAConfig.offline(), PBGAConfig's own defaults): fitting a world model
# to a fixed memory, with the operator rates and the refinement chosen on the world-model
# task suite's validation pairs and gradient refinement on (docs/experiments/honest_suite.md).
# The fields, defaults and ranges are pbga_torch.PBGAConfig's, registered by
# pbga_torch.tasks.settings as pbga/base.
defaults:
  - base
  - _self_
