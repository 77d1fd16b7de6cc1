# The shipped model's recipe (src/skysense/assets/skysense-cloud.onnx): the lite0 model
# (EfficientNet-Lite0 from ImageNet, configs/model/lite0.yaml) with cpu_small's settings, the 7
# epochs benchmarks/bench_train.py planned for 60 minutes on this project's 2-core machine, on
# 2,000 images: the original look (`sim dataset --n 1300 --size 640x480 --seed 1`, 1,000 train)
# and every style but 'towering' (benchmarks/bench_styles.py renders both); 'towering' is held
# out to test it. 100 styled val images scored per epoch calibrate its operating conf.
# Reproduce: see the README ("The shipped model").
model: lite0
out: runs/demo
epochs: 7
max_images: 2000
max_val_images: 100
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
