# Default augmentation for airborne cloud segmentation (skysense.datasets.AugmentConfig).
# Each step is an albumentations 2.0.8 transform, validated strictly (a wrong argument is an
# error). Applied to the image and every instance mask together; polygons are re-traced from
# the transformed masks. Photometric steps mimic the sensor and the atmosphere (haze, sun,
# motion blur at high speed, noise, compression); geometric steps stay small, because the
# horizon is roughly level in forward-looking UAV imagery (no vertical flips).
min_area: 16.0
epsilon_px: 0.0    # 0 = lossless polygons (chain-compressed contours)
transforms:
  - name: RandomBrightnessContrast
    p: 0.5
    params: {brightness_limit: [-0.2, 0.2], contrast_limit: [-0.2, 0.2]}
  - name: RandomGamma
    p: 0.3
    params: {gamma_limit: [80, 120]}
  - name: HueSaturationValue
    p: 0.3
    params: {hue_shift_limit: [-10, 10], sat_shift_limit: [-20, 20], val_shift_limit: [-10, 10]}
  - name: RandomFog
    p: 0.15
    params: {fog_coef_range: [0.05, 0.25], alpha_coef: 0.08}
  - name: RandomSunFlare
    p: 0.1
    params: {flare_roi: [0.0, 0.0, 1.0, 0.5], src_radius: 100, num_flare_circles_range: [3, 6]}
  - name: MotionBlur
    p: 0.2
    params: {blur_limit: [3, 9]}
  - name: GaussNoise
    p: 0.2
    params: {std_range: [0.01, 0.05]}
  - name: ImageCompression
    p: 0.2
    params: {quality_range: [50, 95]}
  - name: HorizontalFlip
    p: 0.5
  - name: Affine
    p: 0.5
    params: {scale: [0.9, 1.25], translate_percent: [-0.05, 0.05], rotate: [-5, 5]}
