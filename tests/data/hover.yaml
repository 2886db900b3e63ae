# A long hover for real-time tests: climb to 1 m and hold, then a short hop.
name: hover
duration_s: 30
start_ned_m: [0, 0, 0]
takeoff_alt_m: 1.0
hover_settle_s: 20.0
waypoints:
  - {ned_m: [1, 0, -1.0], speed_mps: 0.5, tolerance_m: 0.25, hold_s: 1}
link: usb-radio-20ms
