# The paper's Darwinist loop: strategies scored by the mean predicted satisfaction through
# the best world model alone, from uniformly drawn remembered perceptions, exploration
# decaying away, training episodes as long as the environment's (`pbga mdb=paper`).
defaults:
  - base
  - _self_
exploration_floor: 0.0
events: false
scored_world_models: 1
pessimism: 0.0
training_episode_steps: null
near_starts: 0.0
current_start: false
