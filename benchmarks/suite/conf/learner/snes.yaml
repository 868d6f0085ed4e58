# EvoTorch's SNES (separable natural evolution strategy) on the fixed maximum sigmoid
# network; fitness: the mean over outputs of the MSE on the memory. Needs the bench extra.
name: snes
popsize: ${population}
# The initial centre is uniform in [-init_bound, init_bound]; its initial spread stdev_init.
init_bound: 1.0
stdev_init: 0.5
