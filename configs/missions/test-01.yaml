# Test mission drawn by `python -m fnn.scenarios` from configs/train/scenarios.yaml, test_seed 1 (never tuned on).
name: test-01
description: 'drawn scenario: 3.018 m/s leg heading 162 deg, climb -0.22 m, wind 3.4
  m/s towards 118 deg, gusts gaussian'
duration_s: 19.4
start_ned_m: [0.0, 0.0, 0.0]
takeoff_alt_m: 1.512
takeoff_speed_mps: 1.0
hover_settle_s: 1.0
yaw_deg: 0.0
waypoints:
- ned_m: [-14.07, 4.526, -1.292]
  speed_mps: 3.018
  tolerance_m: 0.25
  hold_s: 2.0
wind:
  steady_ned_mps: [0.0, 0.0, 0.0]
  events:
  - at_s: 0.818
    steady_ned_mps: [-1.589, 2.991, 0.0]
  gust:
    model: gaussian
    sigma_mps: 0.9
    period_s: 0.5
    axis_ned: [-0.0221, 0.9998, 0.0]
    clip_sigma: 2.0
    seed: 184123696
link: usb-radio-20ms
vehicle: configs/vehicles/poyi2014.yaml
max_tilt_deg: 28
max_speed_mps: 18
