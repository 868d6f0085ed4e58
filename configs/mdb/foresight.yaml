# The Darwinist loop that foresees (`pbga mdb=foresight`): contacts and arrivals foreseen
# by event models and counted in the strategies' expected score, strategies scored through
# 3 ranked world models less their spread, an exploration floor, training episodes of at
# most 100 steps, half the start perceptions near something and the current one among
# them. The defaults are the paper's loop (docs/experiments/mdb_foresight.md).
defaults:
  - base
  - _self_
exploration_floor: 0.05
events: true
scored_world_models: 3
pessimism: 1.0
training_episode_steps: 100
near_starts: 0.5
current_start: true
