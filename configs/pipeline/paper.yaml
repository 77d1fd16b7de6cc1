# The paper's pipeline (Dudek & Stütz 2025, section 2.3; table 5 for the simulation).
# Every improvement of DESIGN.md "The estimation pipeline" is off: this is the reference
# against which configs/pipeline/default.yaml is measured (benchmarks/bench_pipeline.py).
name: paper
sampling:
  baseline_m: 200.0            # 50 or 200 in the paper's simulation
features:                       # Shi–Tomasi + ORB on raw, contrast-enhanced and blurred frames
  images: [raw, clahe, blur]
  detectors: [shi_tomasi, orb]
  shi_tomasi_max_corners: 400
  shi_tomasi_quality: 0.01
  shi_tomasi_min_distance_px: 7.0
  orb_features: 400
  max_per_frame: 2000
tracking:
  max_tracks: 10
  max_frames_per_track: 10
  lk_window_px: 21
  lk_levels: 4
  forward_backward_px: 0.0      # the paper describes no forward-backward check
filters:
  contour: true
  ransac: true
  ransac_px: 10.0               # 20 for flight data
  merge_duplicates_px: 0.0      # the paper keeps duplicates across parallel tracks
  mask_hold_frames: 0           # the contour filter uses the latest mask alone
  mask_hold_min_loss: 0.3
triangulation:
  absolute_poses: false         # poses relative to the initial frame, as the paper
  refine: true
  min_angle_deg: 0.0
plausibility:
  max_reprojection_px: 10.0     # 100 for flight data
  max_range_m: 20000.0
cluster:
  enabled: true
  eps_m: 300.0
  min_samples: 5
grid:
  cell_m: 300.0
  full_evidence_points: 20
  gain: 0.25
  decay: 0.75
  occupied: 0.5
  decay_visible_only: false     # every cell without points decays
  free_occluded_2d: false
  min_p: 0.001
  extent_m: 30000.0
wind:
  remove: false
  ned_ms: [0.0, 0.0, 0.0]
