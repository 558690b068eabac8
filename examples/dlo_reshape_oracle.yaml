# Rope reshaping (DLO paper, Sec. V): threshold perception -> grid/path state -> oracle grasp ->
# projection release, evaluated on held-out scenarios. The simulator section is added by the
# MuJoCo backend; this spec already validates every other stage.
name: dlo_reshape_oracle
seed: 7
description: Oracle (greedy on ground truth) baseline of the rope-reshaping pipeline.

perception:
  plugin: threshold
  params:
    method: otsu
    polarity: dark
    n_keypoints: 64

representation:
  plugin: grid_path
  params: {rows: 10, cols: 16, grid_threshold: 0.1}

policy:
  plugin: oracle

release:
  plugin: projection
  params: {angle: line_fit}

task:
  plugin: rope_reshape
  params:
    library_size: 30
    success_threshold: 0.9
    max_steps: 18

evaluate:
  scenarios: 30
  seed: 10000
  max_steps: 18
  milestones: [12, 18]
  baselines: [random, random_free_point, path_order]
