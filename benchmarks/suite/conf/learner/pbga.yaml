# PBGA (pbga_torch.PBGA). Every key of `config` is a PBGAConfig field, passed as it is;
# null keeps the field's default. Fields not listed here: +learner.config.FIELD=VALUE.
name: pbga
config:
  population: ${population}
  mutation_rate: null
  mutation_scale: null
  init_scale: null
  crossover_rate: null
  promoter_mutation_rate: null
  tournament_size: null
  mutation_adaptation: null
