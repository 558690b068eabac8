# The first stage of the shipped rope network (plugins/perception/learned/weights/rope.yaml continues it):
# 12,000 steps from random weights, run from the repository root after
# `manipipe perception-data examples/perception/data.yaml --out data/dlo_frames`:
#   .venv/bin/manipipe perception-train plugins/perception/learned/weights/rope_base.yaml --out runs/rope_base
kind: rope
dataset: data/dlo_frames
input_size: [320, 208]      # 960x600 renders fitted at a third (320x200, 4 px reflected above and below)
crop_size: [160, 96]        # trained on random windows, run on the whole image
widths: [16, 32, 64, 96]
steps: 12000
batch_size: 8
learning_rate: 0.002
weight_decay: 0.0001
seed: 0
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
