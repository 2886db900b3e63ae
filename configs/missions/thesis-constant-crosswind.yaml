# The seed's chapter 8 study: Constant 1.5 m/s crosswind blowing east from 4 s into the leg (seed 8.4.1, figures 8-14 to 8-16).
# Hover at (0, 0, 1) (thesis x, y, z-up), then fly 66.15 m north at 3.5 m/s and stop.
name: thesis-constant-crosswind
description: "Constant 1.5 m/s crosswind blowing east from 4 s into the leg (seed 8.4.1, figures 8-14 to 8-16)."
duration_s: 40                 # hard stop (nominal mission time ~27 s)
start_ned_m: [0, 0, 0]         # on the ground
takeoff_alt_m: 1.0
takeoff_speed_mps: 0.5
hover_settle_s: 3.0
yaw_deg: 0
waypoints:
  - {ned_m: [66.15, 0, -1.0], speed_mps: 3.5, tolerance_m: 0.25, hold_s: 3}
wind:
  steady_ned_mps: [0, 0, 0]
  events:                      # at_s counts from the start of the first leg
    # 3.5 m/s is reached in ~2 s; the wind arrives after ~2 s more of steady cruise
    - {at_s: 4.0, steady_ned_mps: [0, 1.5, 0]}
link: usb-radio-20ms
vehicle: configs/vehicles/poyi2014.yaml
max_tilt_deg: 28                # section 8.5: pitch and roll demands limited to 28 deg
max_speed_mps: 18              # section 8.5: speed demand saturation
