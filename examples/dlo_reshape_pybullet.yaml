# The same job as dlo_reshape_mujoco.yaml on PyBullet: only `name` and `simulator.plugin` differ.
# A capsule-chain rope on a table under a 960x600 overhead camera (TinyRenderer); threshold
# perception; the 10x16 grid/path state; the oracle grasp policy (greedy on ground truth) with the
# projection release; evaluated on held-out scenarios against the path_order baseline.
name: dlo_reshape_pybullet
seed: 7
description: >
  Oracle grasp policy with projection release on PyBullet (floating gripper), evaluated on held-out
  (initial shape, target) scenarios; path_order as the baseline.

simulator:
  plugin: pybullet

perception:
  plugin: threshold
  params: {method: otsu, polarity: dark}

representation:
  plugin: grid_path
  params: {rows: 10, cols: 16, grid_threshold: 0.1}

policy:
  plugin: oracle

release:
  plugin: projection

task:
  plugin: rope_reshape
  params:
    library_size: 30
    success_threshold: 0.9
    max_steps: 18
    scene:
      kind: rope_on_table
      rope: {segments: 35, length: 0.5, radius: 0.006}
      camera: {width: 960, height: 600, fovy_deg: 34.7, distance: 0.8}
      appearance: {table: plain}

evaluate:
  scenarios: 6
  seed: 10000
  max_steps: 18
  milestones: [12, 18]
  figures: 6
  baselines: [path_order]
