# TensorBoard event files under <run dir>/tensorboard.
_target_: pbga_torch.tracking.tensorboard.TensorBoardLogger
# Histograms of expressed units every this many iterations.
histogram_every: 1
