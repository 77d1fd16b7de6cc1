# The shipped demo model's recipe (src/skysense/assets/skysense-cloud-n.onnx): cpu_small with the
# epoch count benchmarks/bench_train.py planned for a 15-minute budget on a 2-core machine
# (12 epochs at 384x288, 15 min, bfloat16 on its AMX Xeon), on the 1,000 training images of
# `skysense sim dataset --n 1300 --size 640x480 --seed 1 --val-frac 0.2308` (300 held out; 30
# of them scored after each epoch). Reproduce: see the README ("The shipped model").
model: n
out: runs/demo
epochs: 12
max_images: 1000
max_val_images: 30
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
