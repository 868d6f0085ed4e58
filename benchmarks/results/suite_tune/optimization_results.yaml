name: optuna
best_params:
  learner.config.mutation_rate: 0.13152784742848286
  learner.config.mutation_scale: 0.02806723561646898
  learner.config.init_scale: 2.95612027000463
  learner.config.crossover_rate: 0.33342226314113055
  learner.config.promoter_mutation_rate: 0.003521754088374616
  learner.config.tournament_size: 3
best_value: 0.11017819117125441
