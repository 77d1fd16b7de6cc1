# skysense's default pipeline: the paper's (configs/pipeline/paper.yaml) plus the improvements
# of DESIGN.md "The estimation pipeline" that measurably helped in benchmarks/bench_pipeline.py
# (quick mode: paper-approach at 250 kt; --ablate flips each switch). Each has its own switch.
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
  # ON: duplicates across parallel tracks merged. Off at 50 m: outliers > 1 km 12 % (vs 0 %),
  # inside < 7 km 98.4 % (vs 99.5 %), and 3x the iteration time (no longer real time).
  merge_duplicates_px: 2.0
  # ON: a cloud region of the previous sample frame that lost >= 30 % of its area in the new
  # mask is warped forward by the tracked motion and kept for the contour filter, at most 2
  # frames in a row; new tracks start only in the fresh mask. paper-approach, 250 kt: with
  # true masks a no-op at 50 and 200 m; with the shipped n model the same figures (its mask
  # vanishes from 2.4 km: held 2 frames, +4 cells, all inside, at 50 m). With the mask
  # withheld in every third sample frame, 50 m: off, first inside 4.6 km (vs 14.7 km) and
  # 0-12 % of the occupied cells per 1 km bin; on, 14.7 km and 83-99 % (inside < 7 km
  # 99.85 % vs 99.86 %). At 200 m: off 10.6 km, 0-4 %; on 14.3 km (as clean), 83-100 %.
  # Costs about 5 ms per 800x600 sample frame.
  mask_hold_frames: 2
  mask_hold_min_loss: 0.3
  # ON: every cloud mask grown by 6 px (square kernel) before features are found and
  # filtered. The model's masks miss the rim (held-out stills: pixel precision 0.993, recall
  # 0.919), and the rim is where the corners are; its masks are upsampled from 1/4-scale
  # prototypes (at its 384x288 input one cell is 8 px of an 800x600 frame). paper-approach
  # 250 kt, single runs, the model's cells over the true-mask run's (both grown), worst 1 km
  # bin < 10 km at 50 / 200 m: 0 px 81 / 82 %, 3 px 89.5 / 94.6 %, 4 px 90.3 / 95.9 %,
  # 5 px 93.4 / 96.6 %, 6 px 95.1 / 97.4 %, 8 px 97.9 / 99.3 %: 6 px is the smallest with
  # >= 95 % at both. With true masks 6 px keeps 97-105 % of the ungrown run's cells per bin;
  # inside < 7 km 99.7-99.9 % and the first inside cell unchanged at every setting. The
  # flight bench (70 and 250 kt, 50 and 200 m): worst bin 95-98 % in all four.
  mask_dilate_px: 6
triangulation:
  # OFF: absolute poses for every view. The paper's poses relative to the initial frame are
  # the same projective geometry in float64; the benchmark showed identical figures.
  absolute_poses: false
  refine: true
  # ON: points whose rays meet flatter than this are held back (focus of expansion). Off at
  # 50 m: inside > 11 km 89 % (vs 100 %); at 200 m no change.
  min_angle_deg: 0.3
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
  # ON: only cells the camera could see decay. Off: inside < 7 km 98.8 % (vs 99.3 %) at 200 m,
  # 99.2 % (vs 99.5 %) at 50 m; memory stays bounded by extent_m.
  decay_visible_only: true
  # ON: free and occluded/outside-view cells in the 2D grid (figure 3a's white and orange).
  # Display only: the 3D metrics are identical either way.
  free_occluded_2d: true
  min_p: 0.001
  extent_m: 30000.0
wind:
  # ON, but a no-op until a wind is given (ned_ms here or skysense run --wind-ned N,E,D). With a
  # 9.4 m/s wind at 70 kt, 200 m: inside > 11 km 97 % (vs 0 %), < 7 km 77 % (vs 0 %).
  remove: true
  ned_ms: [0.0, 0.0, 0.0]
