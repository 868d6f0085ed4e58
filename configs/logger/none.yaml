# No TensorBoard events (the summary, the models and the PNG figures are still written).
_target_: pbga_torch.tracking.tensorboard.NullLogger
