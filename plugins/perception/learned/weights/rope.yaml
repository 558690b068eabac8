# The recipe of the shipped rope network (plugins/perception/learned/weights/rope.ckpt: the cable mask and the
# end-point detector in one RopeNet): a second cosine schedule of 12,000 steps from the weights of its first
# stage (rope_base.yaml), at half the peak rate, on another stream of crops. From the repository root, after
# `manipipe perception-data examples/perception/data.yaml --out data/dlo_frames`:
#   .venv/bin/manipipe perception-train plugins/perception/learned/weights/rope_base.yaml --out runs/rope_base
#   .venv/bin/manipipe perception-train plugins/perception/learned/weights/rope.yaml --out runs/rope
#   cp runs/rope/weights.ckpt plugins/perception/learned/weights/rope.ckpt
kind: rope
dataset: data/dlo_frames
init: runs/rope_base/weights.ckpt   # the first stage's weights (rope_base.yaml)
input_size: [320, 208]      # 960x600 renders fitted at a third (320x200, 4 px reflected above and below)
crop_size: [160, 96]        # trained on random windows, run on the whole image
widths: [16, 32, 64, 96]
steps: 12000
batch_size: 8
learning_rate: 0.001
weight_decay: 0.0001
seed: 1
held_out_every: 10
checkpoint_every: 250
log_every: 20
threads: 1
sigma_cells: 1.5
threshold: 0.3
endpoint_weight: 1.0
ends: every_cable           # the detector finds every cable's ends; ariadne walks between them and picks the rope
fit: sampled                # frames fitted by a bilinear sample (the weights were trained so; `area` averages)
mask_labels: binary         # the mask head taught 1 wherever a sample touches a cable (`area`: its coverage)
