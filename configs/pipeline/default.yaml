# skysense's default pipeline: the paper's (configs/pipeline/paper.yaml) plus the improvements
# of DESIGN.md "The estimation pipeline" that measurably helped in benchmarks/bench_pipeline.py.
# Each improvement has its own switch; the comment says what the benchmark showed.
name: default
sampling:
  baseline_m: 200.0
features:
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
  forward_backward_px: 0.0
filters:
  contour: true
  ransac: true
  ransac_px: 10.0
  merge_duplicates_px: 2.0      # improvement: duplicates across parallel tracks merged
triangulation:
  absolute_poses: false         # improvement (off: no measurable change, see below): absolute poses
  refine: true
  min_angle_deg: 0.3            # improvement: points whose rays meet flatter are held back
plausibility:
  max_reprojection_px: 10.0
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
  decay_visible_only: true      # improvement: only cells the camera could see decay
  free_occluded_2d: true        # improvement: free and occluded cells in the 2D grid
  min_p: 0.001
  extent_m: 30000.0
wind:
  remove: false                 # improvement (needs the wind): set ned_ms and turn on
  ned_ms: [0.0, 0.0, 0.0]
