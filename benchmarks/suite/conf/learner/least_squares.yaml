# An affine map fitted to the memory by least squares, clipped to [0, 1]
# (pbga_torch.baselines.LeastSquares); fitted once on a fixed memory, after every pair on a stream.
name: least_squares
