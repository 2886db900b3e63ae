# Test mission drawn by `python -m fnn.scenarios` from configs/train/scenarios.yaml, test_seed 1 (never tuned on).
name: test-06
description: 'drawn scenario: 7.607 m/s leg heading 136 deg, climb -0.98 m, wind 5.2
  m/s towards 79 deg, gusts gaussian'
duration_s: 18.4
start_ned_m: [0.0, 0.0, 0.0]
takeoff_alt_m: 1.861
takeoff_speed_mps: 1.0
hover_settle_s: 1.0
yaw_deg: 0.0
waypoints:
- ned_m: [-19.269, 18.9, -0.879]
  speed_mps: 7.607
  tolerance_m: 0.25
  hold_s: 2.0
wind:
  steady_ned_mps: [0.0, 0.0, 0.0]
  events:
  - at_s: 1.671
    steady_ned_mps: [0.971, 5.074, 0.0]
  gust:
    model: gaussian
    sigma_mps: 1.031
    period_s: 0.5
    axis_ned: [-0.2168, -0.9762, 0.0]
    clip_sigma: 2.0
    seed: 410865002
link: usb-radio-20ms
vehicle: configs/vehicles/poyi2014.yaml
max_tilt_deg: 28
max_speed_mps: 18
