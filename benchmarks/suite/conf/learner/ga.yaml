# EvoTorch's elitist genetic algorithm on the fixed maximum sigmoid network: simulated
# binary crossover of tournament winners, then Gaussian mutation; fitness: the mean over
# outputs of the MSE on the memory. Needs the bench extra.
name: ga
popsize: ${population}
# Initial parameters uniform in [-init_bound, init_bound].
init_bound: 1.0
tournament_size: 4
# SBX distribution index: larger keeps children nearer their parents.
eta: 15.0
mutation_stdev: 0.1
mutation_probability: 0.1
