# The reach-cell application (distribution manipipe-reach-cell): a floating gripper over a table
# learns with tabular Q-learning to reach a target cell of a 4x6 grid over the camera's view,
# trained from random demonstrations and compared with the random policy on held-out targets.
name: reach_cell_q_learning
seed: 5

simulator:
  plugin: mujoco

perception:
  plugin: gripper_cell

representation:
  plugin: cell_pair
  params: {hover_height: 0.03, offset_clip: 1}

policy:
  plugin: q_learning
  params:
    alpha: 0.5
    gamma: 0.9
    epsilon: {start: 0.5, end: 0.05, steps: 80}

release:
  plugin: stay

task:
  plugin: reach_cell
  params: {rows: 4, cols: 6, targets: 8, max_steps: 12, camera_width: 64, camera_height: 40}

train:
  demonstrations: 20
  autonomous: 60
  demonstrator: random
  targets: 8
  change_target_every: 12
  threshold_start: 1.0        # a training episode ends (terminally) only over the target cell
  threshold_end: 1.0
  threshold_step: 0.0

evaluate:
  scenarios: 8
  max_steps: 12
  milestones: [6, 12]
  figures: 0
  baselines: [random]
