# Full-batch Adam on a dense sigmoid network of the maximum size
# (pbga_torch.baselines.AdamMLP): one step per learn on a fixed memory, the steps of
# equal compute per pair on a stream.
name: adam
learning_rate: 0.01
