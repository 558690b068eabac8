# The recipe of the shipped end-point detector (plugins/perception/learned/weights/endpoints.ckpt), run from
# the repository root after `manipipe perception-data examples/perception/data.yaml --out data/dlo_frames`:
#   .venv/bin/manipipe perception-train plugins/perception/learned/weights/endpoints.yaml --out runs/endpoints
#   cp runs/endpoints/weights.ckpt plugins/perception/learned/weights/endpoints.ckpt
kind: endpoints
dataset: data/dlo_frames
input_size: [320, 200]      # 960x600 renders fitted at a third: a 12 mm rope is 4-7 px wide
crop_size: [160, 96]        # trained on random windows, run on the whole image
widths: [16, 32, 64, 96]
steps: 4000
batch_size: 8
learning_rate: 0.002
weight_decay: 0.0001
seed: 0
held_out_every: 10
checkpoint_every: 200
log_every: 20
threads: 2
sigma_cells: 1.5
threshold: 0.3
