# The shipped model's recipe (src/skysense/assets/skysense-cloud.onnx): the lite0 model
# (EfficientNet-Lite0 from ImageNet, configs/model/lite0.yaml) with cpu_small's settings, the 5
# epochs benchmarks/bench_train.py planned for 60 minutes on this project's 2-core machine, on
# 2,800 images (bench_styles.sky_mix): the original look (`sim dataset --n 1300 --size 640x480
# --seed 1`, 1,000 train), every style but 'towering' (1,000) and the sky-only `skyphoto`
# photographs (`--n 1000 --seed 4 --styles skyphoto,noise,jpeg,blur`, 800 train); 'towering' is
# held out to test it, real photographs (SWIMSEG) to choose it. 150 val images scored per epoch,
# skyphoto and styled interleaved, calibrate its operating conf.
# Reproduce: see the README ("The shipped model").
model: lite0
out: runs/demo
epochs: 5
max_images: 2800
max_val_images: 150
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
