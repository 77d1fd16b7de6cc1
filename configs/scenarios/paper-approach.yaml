# The paper's simulated cloud approach (Dudek & Stütz 2025, section 3.2.1 and table 5):
# two cumulus clouds with ground-truth volumes of 4000 x 4000 x 1000 m and 1000 x 1000 x 1300 m
# (north x east x down), their centres about 15 km ahead at the start, approached head-on at
# constant speed and altitude until they leave the field of view. 10 Hz, 800 x 600, 60° x 45°.
# The large cloud sits to the left so that it starts to leave the view about 6 km into the
# approach: at 167 s at 70 kt and 47 s at 250 kt (the paper: about 170 s and 44 s).
name: paper-approach
description: two cumulus clouds approached head-on from 15 km (paper section 3.2.1, table 5)
fps: 10
speed_kt: 70
size: [800, 600]
fov_deg: [60, 45]
origin: {lat: 47.95, lon: 11.60, alt: 1500.0}
ground_alt_m: 500.0
heading_deg: 0.0
start_distance_m: 15000.0
end_distance_m: null        # null: until no cloud is in view
clouds:
  # offset_m: (ahead, right, up) of the truth box centre from the point 15 km ahead
  - {name: large, size_m: [4000, 4000, 1000], offset_m: [0, -3200, 800]}
  - {name: small, size_m: [1000, 1000, 1300], offset_m: [0, 1300, 950]}
sun_elevation_deg: 45
sun_azimuth_deg: 150        # relative to the heading
visibility_m: 100000
# knobs beyond the paper, all off
ins_noise: {position_m: 0.0, attitude_deg: 0.0}
time_offset_s: 0.0
wind_ned_ms: [0.0, 0.0, 0.0]
evolution: 0.0
distortion: [0, 0, 0, 0, 0]
seed: 0
