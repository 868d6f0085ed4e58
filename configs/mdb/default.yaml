# The Darwinist loop: the fields, defaults and ranges of pbga_torch.mdb.MDBConfig,
# registered by pbga_torch.tasks.settings as mdb/base (`pbga --cfg job` prints them all).
defaults:
  - base
  - _self_
