# A short mission for `gcs bench swarm` and the tests (tests/data/short-hop.yaml links here):
# climb to 1 m, hop 5 m north, hold, land.
name: short-hop
duration_s: 20
start_ned_m: [0, 0, 0]
takeoff_alt_m: 1.0
hover_settle_s: 1.0
waypoints:
  - {ned_m: [5, 0, -1.0], speed_mps: 2.0, tolerance_m: 0.25, hold_s: 2}
wind:
  steady_ned_mps: [0, 0, 0]
link: usb-radio-20ms
vehicle: configs/vehicles/poyi2014.yaml
