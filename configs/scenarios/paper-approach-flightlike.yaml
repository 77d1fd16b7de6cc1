# paper-approach with the imperfections of a real flight switched on (the paper's section 4
# discusses them), at the magnitudes of a good tactical-grade GNSS/INS and a careful lab
# calibration. The images are rendered with the true pose and camera; only what is written
# about them is wrong:
#   - meta.csv: INS errors (a bias held for the clip, a random walk, white noise per frame),
#     stamped 0.05 s late with 5 ms of jitter;
#   - clip.yaml: the calibrated camera (focal length 0.5 % long, principal point off by
#     (2, -1.5) px, k1 off by 0.01; the true one is in sim.true_camera) and the INS's stated
#     1-sigma (ins_accuracy, the root-sum-square of the errors below);
#   - the clouds drift with a 3 m/s easterly wind at the aircraft's altitude, 1.5 m/s more per
#     km of height, plus gusts (sigma 0.5 m/s, correlation time 30 s) shared by all clouds:
#     truth.yaml is at t = 0 and truth_motion.csv gives each box's offset and velocity;
#   - slowly evolving clouds, a distorting lens, and a lower, warmer sun.
name: paper-approach-flightlike
description: paper-approach with INS errors, clock offset and jitter, calibration error, wind shear and gusts, cloud evolution and lens distortion
fps: 10
speed_kt: 70
size: [800, 600]
fov_deg: [60, 45]
origin: {lat: 47.95, lon: 11.60, alt: 1500.0}
ground_alt_m: 500.0
heading_deg: 0.0
start_distance_m: 15000.0
end_distance_m: null
clouds:
  - {name: large, size_m: [4000, 4000, 1000], offset_m: [0, -3200, 800]}
  - {name: small, size_m: [1000, 1000, 1300], offset_m: [0, 1300, 950]}
sun_elevation_deg: 20
sun_azimuth_deg: 120
visibility_m: 60000
ins_errors:
  attitude_bias_deg: 0.1
  attitude_random_walk_deg_per_sqrt_s: 0.02
  attitude_white_deg: 0.02
  position_bias_m: 2.0
  position_random_walk_m_per_sqrt_s: 0.2
  position_white_m: 0.5
time_offset_s: 0.05
time_jitter_s: 0.005
calibration_error: {focal_pct: 0.5, principal_px: [2.0, -1.5], distortion: [0.01, 0, 0, 0, 0]}
wind_ned_ms: [0.0, 3.0, 0.0]
wind_shear_ms_per_km: [0.0, 1.5, 0.0]
gusts: {sigma_ms: 0.5, tau_s: 30.0}
evolution: 0.3
distortion: [-0.05, 0.01, 0, 0, 0]
seed: 0
