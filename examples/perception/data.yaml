# `manipipe perception-data examples/perception/data.yaml --out data/dlo_frames`
# Self-labelled rope renders for the learned perception (issue 15): both engines in turn, every look
# (the hard one: any rope and table colours, other cables over and under the rope, moved lights),
# random rope sizes, camera heights and pick-and-drops, then blur / noise / JPEG.
frames: 2000
seed: 0
simulators: [mujoco, pybullet]
scene:
  camera: {width: 960, height: 600}
  appearance: {texture_size: 256, distractors: 6, cables: 3}
randomise:
  appearances: [plain, textured, cluttered, hard, hard]
  camera_distance: [0.7, 0.9]
  look_at_jitter: 0.03
  camera_tilt_deg: [0.0, 6.0]
  rope_length: [0.35, 0.6]
  rope_radius: [0.003, 0.008]
  drops: [0, 2]
  shadows: 0.3
sensor:
  blur: 0.3
  noise: [0.0, 6.0]
  jpeg: 0.5
  jpeg_quality: [40, 95]
