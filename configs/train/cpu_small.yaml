# CPU recipe: the "n" model at a 384x288 input (4:3 images whole, no letterbox bars) with AdamW
# (Ultralytics' own choice for short runs), a short warm-up and cosine decay. Used by
# benchmarks/bench_train.py (with a wall-clock budget) and for the demo model. Photometric
# jitter runs batched on the training device (kornia); flips and small affine changes run per
# sample in the loader (albumentations), on images already resized to the input and cached.
# In 15 minutes on 2 cores (1,000 sim images at 640x480), mask mAP50 on 300 held-out ones:
# 320x320 0.361 (13 epochs), 384x288 0.393 (12 epochs), 512x384 0.348 (7 epochs).
model: n
out: runs/cpu_small
epochs: 12
batch: 16
imgsz: [288, 384]   # [height, width]
optimizer: adamw
lr0: 0.002
lrf: 0.05
momentum: 0.9
weight_decay: 0.0005
warmup_epochs: 0.5
warmup_min_steps: 10
schedule: cosine
ema_decay: 0.9995
ema_tau: 100.0
seed: 0
workers: 0
cache: true
amp: auto
augment:
  min_area: 16.0
  transforms:
    - {name: HorizontalFlip, p: 0.5}
    - {name: Affine, p: 0.3, params: {scale: [0.9, 1.2], translate_percent: [-0.05, 0.05], rotate: [-3, 3]}}
jitter: 0.5
val_conf: 0.001
val_iou: 0.7
max_det: 100
plot_samples: 6
