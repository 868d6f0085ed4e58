"""What a run shows: TensorBoard events (:mod:`~pbga_torch.tracking.tensorboard`),
matplotlib figures (:mod:`~pbga_torch.tracking.figures`) and progress on the terminal or
in the log (:mod:`~pbga_torch.tracking.progress`)."""
