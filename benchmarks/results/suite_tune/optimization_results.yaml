name: optuna
best_params:
  learner.config.mutation_rate: 0.06836142391514136
  learner.config.mutation_scale: 1.4912181362601036
  learner.config.init_scale: 1.9521819653019108
  learner.config.crossover_rate: 0.058093755720855726
  learner.config.promoter_mutation_rate: 0.036414132378748625
  learner.config.tournament_size: 6
  learner.config.mutation_adaptation: 0.04851473408561745
best_value: 0.07388632498142635
