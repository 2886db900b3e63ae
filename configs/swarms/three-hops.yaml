# Three vehicles, each with its own start and waypoints, sharing the rest of the mission.
# `gcs fly-swarm three-hops`; each vehicles: entry overrides sysid, start_ned_m,
# waypoints (and optionally takeoff_alt_m, yaw_deg) of the fields above it.
name: three-hops
description: "Three vehicles 3 m apart hop 5 m north, one of them diagonally."
duration_s: 20
takeoff_alt_m: 1.0
hover_settle_s: 1.0
yaw_deg: 0
wind:
  steady_ned_mps: [0, 0, 0]
link: usb-radio-20ms
vehicle: configs/vehicles/poyi2014.yaml
vehicles:
  - sysid: 1
    start_ned_m: [0, 0, 0]
    waypoints:
      - {ned_m: [5, 0, -1.0], speed_mps: 2.0, tolerance_m: 0.25, hold_s: 2}
  - sysid: 2
    start_ned_m: [0, 3, 0]
    waypoints:
      - {ned_m: [5, 3, -1.5], speed_mps: 2.0, tolerance_m: 0.25, hold_s: 2}
  - sysid: 3
    start_ned_m: [0, 6, 0]
    waypoints:
      - {ned_m: [4, 9, -1.0], speed_mps: 1.5, tolerance_m: 0.25, hold_s: 2}
