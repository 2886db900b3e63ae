# Test mission drawn by `python -m fnn.scenarios` from configs/train/scenarios.yaml, test_seed 1 (never tuned on).
name: test-05
description: 'drawn scenario: 11.542 m/s leg heading 4 deg, climb +1.05 m, wind 5.5
  m/s towards 103 deg, gusts dryden'
duration_s: 17.8
start_ned_m: [0.0, 0.0, 0.0]
takeoff_alt_m: 1.509
takeoff_speed_mps: 1.0
hover_settle_s: 1.0
yaw_deg: 0.0
waypoints:
- ned_m: [37.952, 2.601, -2.558]
  speed_mps: 11.542
  tolerance_m: 0.25
  hold_s: 2.0
wind:
  steady_ned_mps: [0.0, 0.0, 0.0]
  events:
  - at_s: 0.383
    steady_ned_mps: [-1.263, 5.318, 0.0]
  gust:
    model: dryden
    mean_wind_speed_6m_mps: 8.842
    altitude_m: 10.0
    axis_ned: [-0.8716, -0.4903, 0.0]
    seed: 768793750
link: usb-radio-20ms
vehicle: configs/vehicles/poyi2014.yaml
max_tilt_deg: 28
max_speed_mps: 18
