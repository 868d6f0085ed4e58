name: optuna
best_params:
  learner.config.mutation_rate: 0.25073073711522026
  learner.config.mutation_scale: 0.03353731795012662
  learner.config.init_scale: 0.9383166639566234
  learner.config.crossover_rate: 0.41753196040984514
  learner.config.promoter_mutation_rate: 0.09725873635191189
  learner.config.tournament_size: 5
  learner.config.mutation_adaptation: 0.1913095861163636
  +learner.config.refinement_steps: 31
  +learner.config.refinement_rate: 0.005621234279819995
best_value: 0.02658928560965211
