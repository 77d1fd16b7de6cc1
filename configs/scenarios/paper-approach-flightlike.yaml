# paper-approach with the imperfections of a real flight switched on (the paper's section 4
# discusses them): INS noise on the written metadata, a small image/metadata time offset,
# wind drifting the clouds (truth.yaml is at t = 0; clip.yaml's wind_ned gives the drift),
# slowly evolving clouds, a calibrated-but-imperfect lens, and a lower, warmer sun.
name: paper-approach-flightlike
description: paper-approach with INS noise, time offset, wind, cloud evolution and lens distortion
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
ins_noise: {position_m: 2.0, attitude_deg: 0.1}
time_offset_s: 0.05
wind_ned_ms: [0.0, 3.0, 0.0]
evolution: 0.3
distortion: [-0.05, 0.01, 0, 0, 0]
seed: 0
