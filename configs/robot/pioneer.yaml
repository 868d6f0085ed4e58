# Pioneer 2 following the walls of an L-shaped room (pbga_torch.envs.pioneer).
# World model: (4 virtual sensors, linear speed, angular speed) -> next 4 virtual sensors.
name: pioneer
env: pbga_torch/Pioneer-v0
env_kwargs:
  period: 0.25
  max_steps: 1000
  wall_distance: 0.5
  follow_side: right
  terminate_on_collision: true
perception: pbga_torch.envs.pioneer.WORLD_MODEL_PERCEPTION
perception_names: [left, front_left, front_right, right]
# The measured speeds read the commanded (linear, angular) action back.
action_feedback: pbga_torch.envs.pioneer.SPEEDS
# Satisfaction: wall x (clear + forward) / 2: the wall at wall_distance on follow_side gates
# the front clear and moving forward, so nothing satisfies without the followed wall in range.
satisfaction:
  _target_: pbga_torch.envs.pioneer.satisfaction
  _partial_: true
  wall_distance: ${robot.env_kwargs.wall_distance}
  side: ${robot.env_kwargs.follow_side}
# Success: no collision, and the followed wall in range on 75% of the steps.
success: wall_in_range
success_share: 0.75
circular: null
# The virtual sensors read near walls low: the strategies' rollouts start from such
# perceptions more often (mdb.near_starts).
proximity: pbga_torch.envs.pioneer.VIRTUAL_SENSORS
# Baselines on the same evaluation episodes: full speed ahead without turning, and a
# hand-written wall follower (its constants gain, search and brake tuned on training
# episodes, benchmarks/hand_controller_tuning.py; e.g. `+robot.hand_controller.search=2`).
straight: [1.0, 0.0]
hand_controller:
  _target_: pbga_torch.envs.pioneer.hand_controller
  _partial_: true
  wall_distance: ${robot.env_kwargs.wall_distance}
  side: ${robot.env_kwargs.follow_side}
# Iterations after which the steering switches between intact and mirrored (it turns right
# when it means left; pbga_torch.envs.changes), e.g. [200, 400]; empty: never.
mirrored_steering: []
