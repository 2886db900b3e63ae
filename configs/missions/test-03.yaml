# Test mission drawn by `python -m fnn.scenarios` from configs/train/scenarios.yaml, test_seed 1 (never tuned on).
name: test-03
description: 'drawn scenario: 11.147 m/s leg heading 166 deg, climb -0.31 m, wind
  1.3 m/s towards 169 deg, gusts none'
duration_s: 19.1
start_ned_m: [0.0, 0.0, 0.0]
takeoff_alt_m: 1.981
takeoff_speed_mps: 1.0
hover_settle_s: 1.0
yaw_deg: 0.0
waypoints:
- ned_m: [-44.193, 10.858, -1.673]
  speed_mps: 11.147
  tolerance_m: 0.25
  hold_s: 2.0
wind:
  steady_ned_mps: [0.0, 0.0, 0.0]
  events:
  - at_s: 1.032
    steady_ned_mps: [-1.262, 0.241, 0.0]
link: usb-radio-20ms
vehicle: configs/vehicles/poyi2014.yaml
max_tilt_deg: 28
max_speed_mps: 18
