# The rope-reshaping pipeline on the hard look (issue 15): any rope and table colours, a photograph-like
# table, other cables over and under the rope, moved lights. Perception is the paper's: Ariadne's walk on
# the learned cable mask between the learned detector's end points (both from the shipped RopeNet), which
# learns within each episode from the robot's own grasps which cable is the rope (feedback: grasps).
# The oracle grasps cells of the perceived grid, so what perception gets wrong, it pays for; success is
# judged on the simulator's rope (success_on: ground_truth), so a wrong percept cannot count as solved.
#   .venv/bin/manipipe run examples/dlo_reshape_cluttered.yaml --out runs
# (add --workers 2 to evaluate the scenarios in two processes: the same numbers, about half the time)
# The same scenarios with the simulator's perception and with thresholding (the baseline that falls):
#   .venv/bin/manipipe run examples/dlo_reshape_cluttered.yaml --out runs -o perception.plugin=ground_truth \
#       -o perception.params={} -o name=dlo_reshape_cluttered_ground_truth
#   .venv/bin/manipipe run examples/dlo_reshape_cluttered.yaml --out runs -o perception.plugin=threshold \
#       -o "perception.params={method: otsu, polarity: dark}" -o name=dlo_reshape_cluttered_threshold
# Targets given as their key-point paths instead of perceived from their images (add to both runs):
#       -o task.params.target_grid=drawn
# Ariadne on each image alone:  -o perception.params.feedback=none
name: dlo_reshape_cluttered
seed: 7
description: >
  Oracle grasp policy with projection release on MuJoCo, on the hard look, perceived by Ariadne on the
  learned cable mask between the detected end points; evaluated on 6 held-out scenarios.

simulator:
  plugin: mujoco

perception:
  plugin: ariadne
  params: {mask: learned, endpoints: detector, bands: 3}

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
    success_on: ground_truth
    max_steps: 18
    scene:
      kind: rope_on_table
      rope: {segments: 35, length: 0.5, radius: 0.006}
      camera: {width: 960, height: 600, fovy_deg: 34.7, distance: 0.8}
      appearance: {table: hard, distractors: 6, cables: 3}

evaluate:
  scenarios: 6
  seed: 10000
  max_steps: 18
  milestones: [12, 18]
  figures: 6
