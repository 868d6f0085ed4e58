# Hermes II hexapod walking to a beacon past three box obstacles (pbga_torch.envs.hermes).
# World model: (distance, angle, IR left, IR front, IR right, turn) -> the next five.
# `robot=hermes_paper` is the paper's task: distance and angle only, no obstacles.
name: hermes
env: pbga_torch/Hermes-v0
env_kwargs:
  period: 0.5
  max_steps: 400
  distance_noise: 0.0
  angle_noise: 0.0
  reach_radius: 0.2
  terminate_on_collision: true
  obstacles: true
  # IR readings per period, of which each IR entry keeps the nearest (8 holds what the
  # swinging legs sweep past; 1 reads once, at the period's end, as the paper's sensing).
  ir_samples: 8
perception: pbga_torch.envs.hermes.OBSTACLE_PERCEPTION
perception_names: [distance, angle, ir_left, ir_front, ir_right]
action_feedback: null
# Satisfaction: closeness to the objective, more when facing it, falling to 0 as the
# front virtual IR reading goes below 0.15 m (what the robot walks into; arriving beside a
# wall or a box is not punished). `robot.satisfaction.clearance=nearest` cuts it by the
# nearest of the three virtual readings instead (with `robot.env_kwargs.ir_samples=1`, the
# earlier default task). `+robot.satisfaction.reached=0.0589` makes it 1 at the objective
# (the distance reading at reach_radius 0.2 m; docs/experiments/mdb_oracle.md).
satisfaction:
  _target_: pbga_torch.envs.hermes.obstacle_satisfaction
  _partial_: true
  clearance: front
success: reached
success_share: null
# The angle wraps around (0 and 1 are both straight behind).
circular: pbga_torch.envs.hermes.ANGLE
# The virtual IR entries read near obstacles and walls low: the strategies' rollouts start
# from such perceptions more often (mdb.near_starts).
proximity: pbga_torch.envs.hermes.VIRTUAL_IR
# Baselines on the same evaluation episodes: walking straight, and a hand-written
# controller that turns towards the objective and away from what the IR sensors see (its
# constants full_turn, alert and side_guard tuned on training episodes,
# benchmarks/hand_controller_tuning.py; e.g. `+robot.hand_controller.side_guard=1`).
straight: [0.0]
hand_controller:
  _target_: pbga_torch.envs.hermes.hand_controller
  _partial_: true
# Iterations after which the steering switches between intact and mirrored (it turns right
# when it means left; pbga_torch.envs.changes), e.g. [200, 400]; empty: never.
mirrored_steering: []
