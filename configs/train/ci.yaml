# Tiny recipe for `make test`: the "n" model on a toy dataset (skysense.datasets.toy) at
# 128 px, a few epochs, no worker processes. It must finish in well under two minutes on two
# CPU cores and its loss must fall (tests/training/test_training_run.py checks both).
model: n
out: runs/ci
epochs: 5
batch: 8
imgsz: 128
optimizer: adamw
lr0: 0.003
lrf: 0.1
momentum: 0.9
weight_decay: 0.0005
warmup_epochs: 0.5
warmup_min_steps: 1
schedule: cosine
ema_decay: 0.9999
ema_tau: 20.0
seed: 0
workers: 0
threads: 1          # make test runs two test processes on two cores
augment:
  transforms:
    - {name: HorizontalFlip, p: 0.5}
    - {name: RandomBrightnessContrast, p: 0.5, params: {brightness_limit: [-0.1, 0.1], contrast_limit: [-0.1, 0.1]}}
jitter: 0.5
val_conf: 0.001
val_iou: 0.7
max_det: 100
plot_samples: 4
