# The conveyor pick-and-place pipeline of the second paper: proximity beams only, the phased MDP
# (pre-pick coordinate, then pick coordinate and grasp pose), a tabular learner, OMPL RRT-Connect
# for the arm's planned moves. The examples conveyor_q_learning_mujoco.yaml and
# conveyor_sarsa_pybullet.yaml differ only in simulator.plugin and policy.plugin.
name: conveyor_pick_place
seed: 11

simulator:
  plugin: mujoco

perception:
  plugin: proximity

representation:
  plugin: phase_tuple

policy:
  plugin: q_learning
  params:
    alpha: 0.5
    gamma: 0.9
    epsilon: {start: 0.5, end: 0.02, steps: 150}
    explore_valid_only: true

release:
  plugin: bin

planner:
  plugin: ompl
  params: {planner: RRTConnect, time_limit: 1.0, simplify: true, resolution: 0.005}

task:
  plugin: conveyor_pick_place
  params:
    shapes: [cuboid]
    speeds: [medium]
    alignments: [left, center, right]
    reward: paper

train:
  demonstrations: 0
  autonomous: 180
  demonstrator: random
  change_target_every: 3
  threshold_start: 1.0
  threshold_end: 1.0
  threshold_step: 0.0

evaluate:
  scenarios: 9
  max_steps: 2
  milestones: [2]
  figures: 0
  baselines: [random, conveyor_oracle]
