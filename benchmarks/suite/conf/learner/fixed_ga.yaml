# The fixed-topology GA: PBGA with every promoter on for good
# (pbga_torch.baselines.fixed_topology_config), the same operators and rates otherwise.
# Every key of `config` is a PBGAConfig field, passed as it is; null keeps the field's
# default (the promoter fields are then fixed). Other fields: +learner.config.FIELD=VALUE.
name: fixed_ga
config:
  population: ${population}
  mutation_rate: null
  mutation_scale: null
  init_scale: null
  crossover_rate: null
  tournament_size: null
