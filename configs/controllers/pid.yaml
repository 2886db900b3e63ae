# Gains of the cascaded PID baseline (fnn/pid.py).  Units in every name; rates in 1/s,
# integral gains in 1/s^2.  The design procedure and the margins each set gives are in
# docs/PID.md (`python -m fnn.pid` recomputes them).
#
# onboard:           the vehicle's own loops (no link), 250-1000 Hz; margins computed at 250 Hz.
# offboard_motors:   the whole cascade on the ground at 50 Hz across the link (20 ms each way).
# offboard_attitude: ground position -> velocity at 50 Hz; the vehicle's onboard attitude loops.
onboard:
  rate_hz: 250
  position:
    kp_horizontal_1_s: 0.9
    kp_vertical_1_s: 2.0
    max_horizontal_speed_mps: 18.0     # seed section 8.0
    max_climb_mps: 3.0
    max_descent_mps: 2.0
  velocity:
    kp_horizontal_1_s: 3.0
    ki_horizontal_1_s2: 0.3
    kp_vertical_1_s: 8.0
    ki_vertical_1_s2: 8.0
    max_integral_horizontal_mps2: 3.0
    max_integral_vertical_mps2: 4.0
    max_integrated_error_horizontal_mps: 0.1
    max_integrated_error_vertical_mps: 0.3
    max_tilt_deg: 28.0                  # seed section 8.0
  attitude:
    kp_roll_pitch_1_s: 8.0
    kp_yaw_1_s: 3.0
    max_rate_roll_pitch_deg_s: 220.0
    max_rate_yaw_deg_s: 90.0
  rate:
    kp_roll_pitch_1_s: 25.0
    ki_roll_pitch_1_s2: 50.0
    kd_roll_pitch: 0.0
    kp_yaw_1_s: 10.0
    ki_yaw_1_s2: 10.0
    kd_yaw: 0.0
    max_integral_rad_s2: 20.0
    derivative_cutoff_hz: 30.0
  motor:
    lag_compensation: true
    closed_loop_time_constant_s: 0.03
    use_measured_speed: true

offboard_motors:
  rate_hz: 50
  position:
    kp_horizontal_1_s: 0.5
    kp_vertical_1_s: 1.2
    max_horizontal_speed_mps: 18.0
    max_climb_mps: 2.0
    max_descent_mps: 1.5
  velocity:
    kp_horizontal_1_s: 1.5
    ki_horizontal_1_s2: 0.15
    kp_vertical_1_s: 4.0
    ki_vertical_1_s2: 1.5
    max_integral_horizontal_mps2: 3.0
    max_integral_vertical_mps2: 4.0
    max_integrated_error_horizontal_mps: 0.1
    max_integrated_error_vertical_mps: 0.3
    max_tilt_deg: 28.0
  attitude:
    kp_roll_pitch_1_s: 3.0
    kp_yaw_1_s: 1.0
    max_rate_roll_pitch_deg_s: 120.0
    max_rate_yaw_deg_s: 60.0
  rate:
    kp_roll_pitch_1_s: 6.0
    ki_roll_pitch_1_s2: 2.0
    kd_roll_pitch: 0.05
    kp_yaw_1_s: 3.0
    ki_yaw_1_s2: 1.0
    kd_yaw: 0.0
    max_integral_rad_s2: 10.0
    derivative_cutoff_hz: 8.0
  motor:
    lag_compensation: true
    closed_loop_time_constant_s: 0.04
    use_measured_speed: false          # telemetry's rotor speeds are a link delay old

offboard_attitude:
  rate_hz: 50
  position:
    kp_horizontal_1_s: 0.9
    kp_vertical_1_s: 1.8
    max_horizontal_speed_mps: 18.0
    max_climb_mps: 3.0
    max_descent_mps: 2.0
  velocity:
    kp_horizontal_1_s: 2.5
    ki_horizontal_1_s2: 0.3
    kp_vertical_1_s: 6.0
    ki_vertical_1_s2: 5.0
    max_integral_horizontal_mps2: 3.0
    max_integral_vertical_mps2: 4.0
    max_integrated_error_horizontal_mps: 0.1
    max_integrated_error_vertical_mps: 0.3
    max_tilt_deg: 28.0
