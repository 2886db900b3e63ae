# Test mission drawn by `python -m fnn.scenarios` from configs/train/scenarios.yaml, test_seed 1 (never tuned on).
name: test-02
description: 'drawn scenario: 5.245 m/s leg heading 104 deg, climb -0.66 m, wind 3.2
  m/s towards -107 deg, gusts dryden'
duration_s: 18.2
start_ned_m: [0.0, 0.0, 0.0]
takeoff_alt_m: 1.33
takeoff_speed_mps: 1.0
hover_settle_s: 1.0
yaw_deg: 0.0
waypoints:
- ned_m: [-4.9, 19.898, -0.665]
  speed_mps: 5.245
  tolerance_m: 0.25
  hold_s: 2.0
wind:
  steady_ned_mps: [0.0, 0.0, 0.0]
  events:
  - at_s: 0.525
    steady_ned_mps: [-0.93, -3.088, 0.0]
  gust:
    model: dryden
    mean_wind_speed_6m_mps: 5.882
    altitude_m: 10.0
    axis_ned: [0.1899, -0.9818, 0.0]
    seed: 59182744
link: usb-radio-20ms
vehicle: configs/vehicles/poyi2014.yaml
max_tilt_deg: 28
max_speed_mps: 18
