# The rope-reshaping pipeline with a robot arm on PyBullet: the Franka Panda (pybullet_data's URDF,
# Apache-2.0) beside the camera's view, parked out of view before each image, moved between the
# approach points by OMPL's RRTConnect in joint space (the scene's collision checker as validity),
# descending and lifting along Cartesian straight lines solved by damped-least-squares IK. The
# planned paths are simplified (shortcut): an unsimplified RRT path wanders and whips the held rope.
# The same spec as examples/dlo_reshape_arm_mujoco.yaml with the other engine.
name: dlo_reshape_arm_pybullet
seed: 7
description: >
  Oracle grasp policy (drag-model lookahead) with projection release on PyBullet, executed by a
  Panda arm through OMPL RRTConnect; evaluated on held-out scenarios against path_order.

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
  params: {model: drag}

release:
  plugin: projection

planner:
  plugin: ompl
  params: {planner: RRTConnect, time_limit: 2.0, resolution: 0.001, simplify: true}

task:
  plugin: rope_reshape
  params:
    library_size: 30
    success_threshold: 0.9
    max_steps: 12
    scene:
      kind: rope_on_table
      robot: arm
      arm: {name: panda, joint_speed: 2.0, clearance: 0.01}
      rope: {segments: 35, length: 0.5, radius: 0.006}
      camera: {width: 960, height: 600, fovy_deg: 34.7, distance: 0.8}
      appearance: {table: plain}

evaluate:
  scenarios: 3
  seed: 10000
  max_steps: 12
  milestones: [12]
  figures: 3
  baselines: [path_order]
