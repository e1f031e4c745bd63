# @package _global_
# The hard preset: every family, 8 background drivers and noisy sensing.
scenario:
  family: mixed
  traffic_vehicles: 8
  sensor_noise_pos_m: 0.2
  sensor_noise_vel_mps: 0.2
paths:
  data_dir: ${repo:}/data/hard
  models_dir: ${paths.output_dir}/models/hard
