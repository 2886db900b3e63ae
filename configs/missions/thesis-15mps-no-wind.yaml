# The seed's appendix E study: No wind at 15 m/s (seed appendix E, figures E-1, E-2).
# 330 m north at 15 m/s: ~20 s of cruise as in the seed's figures (22 s at 15 m/s,
# 24 s at the 13.7 m/s the tilt limit allows into a 5 m/s headwind).
name: thesis-15mps-no-wind
description: "No wind at 15 m/s (seed appendix E, figures E-1, E-2)."
duration_s: 80                 # hard stop: the headwind caps the speed (tilt limit), so allow for it
start_ned_m: [0, 0, 0]
takeoff_alt_m: 1.0
takeoff_speed_mps: 0.5
hover_settle_s: 3.0
yaw_deg: 0
waypoints:
  - {ned_m: [330, 0, -1.0], speed_mps: 15, tolerance_m: 0.25, hold_s: 3}
wind:
  steady_ned_mps: [0, 0, 0]
link: usb-radio-20ms
vehicle: configs/vehicles/poyi2014.yaml
max_tilt_deg: 28
max_speed_mps: 18
