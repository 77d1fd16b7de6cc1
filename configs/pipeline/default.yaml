# skysense's default pipeline (issue 24: the flight preset of issue 12 became the default):
# the paper's (configs/pipeline/paper.yaml) plus the improvements of DESIGN.md "The
# estimation pipeline" that measurably helped, and what a real flight needs: the wind
# estimated from the images, the sliding-window adjustment of poses and points with the INS
# poses as priors (clip.yaml nav_accuracy), the median range of image neighbours and the test
# against the terrain (clip.yaml terrain_alt_m). Chosen by benchmarks/bench_pipeline.py
# (--ablate and --flight-ablate flip each part); on clips without wind or INS errors it keeps
# what the earlier default (these settings without the flight parts) reached: RESULTS.md,
# "Cloud position estimation under flight conditions". The old name 'flight' is refused
# with a line naming this one.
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
  # flight bench (70 and 250 kt, 50 and 200 m): worst bin 95-98 % in all four. Flight-like
  # clips, the model's masks, worst 1 km bin < 10 km with it / without: 250 kt 50 m 97.8 / 97.0 %, 200 m 99.3 / 97.3 %;
  # 70 kt 50 m 78.9 / 58.9 %, 200 m 73.1 / 64.6 % (true masks at 70 kt 200 m: 70.3 / 78.0 %,
  # the one loss). Clean clips: the model run keeps 93-96 % of the true-mask run's cells per
  # 1 km bin (82-91 % without). Safe only with the terrain test below (see there).
  mask_dilate_px: 6
triangulation:
  # OFF: absolute poses for every view. The paper's poses relative to the initial frame are
  # the same projective geometry in float64; the benchmark showed identical figures.
  absolute_poses: false
  refine: true
  # ON: points whose rays meet flatter than this are held back (focus of expansion). Off at
  # 50 m: inside > 11 km 89 % (vs 100 %); at 200 m no change.
  min_angle_deg: 0.3
  # ON: each point takes the median range of its image neighbours within 40 px whose range is
  # within 15 % of its own (inference/range_smoothing.py); an evolving cloud surface slides
  # under each feature and biases its range by slide / airspeed. True masks, worst 1 km bin
  # below 10 km, off -> on: flight-like 70 kt 200 m 65.1 -> 78.0 %, 50 m 64.5 -> 63.5 %
  # (bins 6-7 km +2 to +8); 250 kt 50 m bins 6-8 km 95.6-97.4 -> 98.3-99.1 %, 200 m 96.5 ->
  # 96.6 % (five bins at 100 %); clean 250 kt 200 m 95.6 -> 100 %, 50 m 99.3 -> 99.9 %.
  range_median_px: 40.0
  range_median_min_points: 5
  range_median_gate: 0.15
  # OFF (0): the drift gate. surface_drift_ms > 0 holds back points whose views' baseline
  # grew across their ray slower than surface_drift_ms / max_drift_range_error
  # (triangulation.cross_speeds: a surface sliding u m/s costs u / that speed of the range).
  # benchmarks/bench_evolution.py, 70 kt, true masks, 1 m/s and 10 % (10 m/s) against off:
  # outliers > 1 km 0-1.3 % of the outside cells at every evolution level (off: 0-23 %),
  # but the first inside cell up to 1.6 km later and the worst 1 km bin lower at evolution
  # 0.2-0.3 (56-66 % against 70-80 %). At 250 kt the flight-like runs with the model come
  # out identical (v sin θ reaches 10 m/s 4.5 degrees off the focus of expansion).
  surface_drift_ms: 0.0
  max_drift_range_error: 0.1
  # ON: the wind gate (issue 24). Points whose range the wind estimate's uncertainty across
  # the flight path would move by more than 10 % are held back (counted in held_drift): the
  # filter's cross-track sigma over the speed their baseline grew across their ray
  # (triangulation.range_error_held; the sigma widened by the innovations, wind.estimate
  # innovation_samples). Flight-like, true masks, wind not given, with it and innovation_samples
  # against neither: 250 kt 200 m outliers > 1 km 0.0 % of the outside cells (vs 14.5 %: at
  # 11-12 km, in front of the small cloud 6 degrees off the focus of expansion, while the INS
  # attitude walk pulled the wind 2.4 m/s low), worst 1 km bin < 10 km 98.9 % (98.5), first
  # inside 13.85 km (same); 50 m 0.0 % (0.0), 97.2 % (97.0), 14.01 km (same); 70 kt 200 m
  # 7.9 % (11.1), 72.9 % (70.3), 13.30 km (same); 70 kt 50 m 5.5 % (10.2), 74.8 % (76.6),
  # 12.37 km (13.10: the cost, sigma 0.55 m/s holds points within 9 degrees of the focus at
  # 36 m/s). Clean 200 m: 250 kt identical; 70 kt first inside 14.08 km (14.28), inside < 7 km
  # 100 % (same). At 15 % the 250 kt 200 m outliers stay at 6.2 %; 5 % costs 400 m there.
  max_wind_range_error: 0.1
plausibility:
  max_reprojection_px: 10.0
  max_range_m: 20000.0
  # ON: where clip.yaml gives terrain_alt_m, points less than 150 m above it go (counted as
  # implausible). Flight-like, 250 kt, 50 m, model masks grown by 6 px: without it a two-frame
  # false positive on the ground (a frame corner) became tracks that the mask hold carried on,
  # and one cell 5 km from any cloud, 1 km below the aircraft, stayed for 154 sample frames
  # (outliers > 1 km: 64 % of the outside cells, 1.3 % of all occupied; worst bin 95.0 %);
  # with it 0 % and 97.8 %. At 200 m (70 and 250 kt) every figure the same with and without.
  min_height_above_terrain_m: 150.0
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
  # a given wind (skysense run --wind-ned N,E,D) is only the estimate's prior here
  remove: true
  ned_ms: [0.0, 0.0, 0.0]
  estimate:
    # ON: the clouds' common drift measured from the tracks every sample frame and filtered
    # (inference/wind_estimate.py). paper-approach-flightlike at 250 kt (true masks, wind not
    # given, the adjustment on): wind error at 8 km 0.8-1.0 m/s; off, the drift of 4-5 m/s
    # stays in the depths.
    enabled: true
    huber_px: 1.0
    iterations: 3
    prior_sigma_ms: 5.0
    # gusts of 0.5 m/s over ~30 s are a random walk of about 0.13 m/s per root second; 0.05
    # followed the drift too slowly (error at 8 km 1.0-1.4 m/s)
    process_sigma_ms_per_sqrt_s: 0.15
    # the along-track wind is unobservable in straight flight and only scales depths; free,
    # noisy tracks walked it to 17 m/s at 50 m. Held at the prior (--wind-ned, or calm air).
    along_track_sigma_ms: 0.5
    # the measurement's own covariance counts pixel noise only and was 10-30x too confident
    # (the filter then gated every later measurement); 15 m of unseen displacement per track
    floor_sigma_m: 15.0
    # measured with the INS poses: the adjustment, run with the wind of the moment, explains
    # an unknown drift as a slow yaw (with adjusted poses the estimate reached 3 of 4.8 m/s)
    adjusted_poses: false
    # ON (3): the filter adapts to its innovations (inference/wind_filter.py): successive
    # measurements share tracks and the INS attitude walk, so their errors are correlated; at
    # 250 kt 200 m they swung from 6 to -0.1 m/s against 4.8 while the filter's sigma said
    # 0.7. Their squared Mahalanobis innovation, averaged over ~3 measurements, scales each
    # measurement's covariance (when above 1), and their excess over its prediction widens
    # the sigma the wind gate above uses. Wind error at 8 km, with / without (and the gate):
    # 250 kt 200 m 0.55 / 0.77, 50 m 0.54 / 0.89; largest error 5-11 km at 200 m 1.2 / 2.1.
    # 70 kt (2.3-2.5 m/s either way) not helped: there the measurement itself is biased
    # (evolving texture), smoothly, and the innovations stay inside their covariance.
    innovation_samples: 3
adjustment:
  # ON: the last 10 sample frames' poses and the tracks' points refined together
  # (inference/adjustment.py), the INS poses as priors with clip.yaml's nav_accuracy. On
  # paper-approach-flightlike at 250 kt with true masks and no wind estimate it alone lifted
  # the worst 1 km bin below 10 km from 77-79 % to 96-97 % (50 and 200 m).
  enabled: true
  window: 10
  loss_px: 1.0
  # 25 points per track, and at most one adjustment per 0.75 s (at 250 kt and 50 m every
  # second sample frame; views in between take the latest correction): p95 iteration with
  # the shipped model 178 ms against 209 ms at 40 points every frame, the same accuracy
  max_points_per_track: 25
  max_iterations: 20
  min_interval_s: 0.75
  # OFF: the shared time offset as a parameter. In straight flight it is invisible to the
  # images (a common along-track shift); the ablation (flight + time_offset) shows no gain
  estimate_time_offset: false
