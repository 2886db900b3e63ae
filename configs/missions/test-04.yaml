# Test mission drawn by `python -m fnn.scenarios` from configs/train/scenarios.yaml, test_seed 1 (never tuned on).
name: test-04
description: 'drawn scenario: 1.554 m/s leg heading 150 deg, climb +0.15 m, wind 0.5
  m/s towards 51 deg, gusts gaussian'
duration_s: 18.7
start_ned_m: [0.0, 0.0, 0.0]
takeoff_alt_m: 1.613
takeoff_speed_mps: 1.0
hover_settle_s: 1.0
yaw_deg: 0.0
waypoints:
- ned_m: [-5.473, 3.131, -1.761]
  speed_mps: 1.554
  tolerance_m: 0.25
  hold_s: 2.0
wind:
  steady_ned_mps: [0.0, 0.0, 0.0]
  events:
  - at_s: 1.705
    steady_ned_mps: [0.315, 0.387, 0.0]
  gust:
    model: gaussian
    sigma_mps: 1.292
    period_s: 0.5
    axis_ned: [0.0634, -0.998, 0.0]
    clip_sigma: 2.0
    seed: 1338934053
link: usb-radio-20ms
vehicle: configs/vehicles/poyi2014.yaml
max_tilt_deg: 28
max_speed_mps: 18
