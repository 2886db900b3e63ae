# The fuzzy-neural flight controller (fnn/hierarchy.py, fnn/train.py, fnn/adaptation.py).
# Seven sub-controllers, each on (e, e_dot, integral of e):
#   position: north, east (-> horizontal acceleration demand, m/s^2), down (-> vertical
#             velocity demand, m/s, NED);
#   attitude: throttle (upward-velocity error -> upward acceleration, m/s^2), roll, pitch, yaw
#             (attitude error rad, -rate rad/s, integral rad s -> angular acceleration rad/s^2).
# kp/kd/ki: the teacher's gains (saturated PID  y = out_max tanh((kp e + kd e_dot + ki ie)/out_max),
# the design the networks imitate; docs/FNN.md "Teacher").  e_scale, e_dot_scale, i_scale: the
# input normalisation (network terms are spread over +-1 of the normalised input; the fuzzy
# adjuster normalises e and e_dot by them too).  i_max: integrator clamp; i_error_max: errors
# up to it are integrated, the rate tapers to 0 at twice it (conditional integration).
rate_hz: 50
max_tilt_deg: 28            # seed section 8.0: roll and pitch demand <= 28 deg
max_speed_mps: 18           # seed section 8.0: speed demand <= 18 m/s
max_position_error_m: 20.0  # horizontal norm clip; a vehicle left behind (tilt-limited headwind) closes fast
integral_accel_gate_mps2: 0.5  # position integrators off while the reference accelerates (ramps)
motor_tau_c_s: 0.04         # the motor-lag lead (fnn.mixer.MotorLead), as the ground PID
drag_feedforward: 1.0
rate_derivative_filter_s: 0.02
loops:
  north:    {kp: 2.0, kd: 2.5, ki: 0.5, out_max: 5.0, e_scale: 1.0, e_dot_scale: 2.0, i_scale: 1.0, i_max: 8.0, i_error_max: 0.5}
  east:     {kp: 2.0, kd: 2.5, ki: 0.5, out_max: 5.0, e_scale: 1.0, e_dot_scale: 2.0, i_scale: 1.0, i_max: 8.0, i_error_max: 0.5}
  down:     {kp: 1.2, kd: 0.0, ki: 0.2, out_max: 2.0, e_scale: 1.0, e_dot_scale: 1.0, i_scale: 1.0, i_max: 8.0, i_error_max: 0.5}
  throttle: {kp: 4.0, kd: 0.0, ki: 1.5, out_max: 6.0, e_scale: 1.0, e_dot_scale: 5.0, i_scale: 0.5, i_max: 2.0, i_error_max: 0.3}
  roll:     {kp: 36.0, kd: 9.0, ki: 10.0, out_max: 40.0, e_scale: 0.5, e_dot_scale: 3.0, i_scale: 0.2, i_max: 1.0, i_error_max: 0.2}
  pitch:    {kp: 36.0, kd: 9.0, ki: 10.0, out_max: 40.0, e_scale: 0.5, e_dot_scale: 3.0, i_scale: 0.2, i_max: 1.0, i_error_max: 0.2}
  yaw:      {kp: 3.0, kd: 3.0, ki: 1.0, out_max: 10.0, e_scale: 1.0, e_dot_scale: 2.0, i_scale: 0.5, i_max: 2.0, i_error_max: 0.3}
# The on-board attitude loop (fnn.flight.FnnOnboard: the FNN attitude controller injected into the
# SITL vehicle for offboard-attitude, run at the vehicle's rate with no link inside its loop).
# Same form as the ground's roll / pitch / yaw sub-controllers, own networks (group
# onboard_rotation of the weights file), trained on this teacher by `gcs train`.  The ground
# teacher's 6 rad/s attitude loop is sized for 50 Hz across the link; on board it would leave a
# 260 ms equivalent lag under the ground position loop, which then fails beyond ~100 ms of link
# round trip.  Here: roll / pitch w_n = 16 rad/s, zeta = 0.8 (kp = w_n^2, kd = 2 zeta w_n) with
# the lead's tau_c = 30 ms (rotor speeds are measured on board; the on-board PID's value): phase
# margin at the plant input 29 deg at 23 rad/s (the on-board PID's 29 deg at 22 rad/s), pitch
# lag -16 / -37 deg at 3 / 6 rad/s (PID -19 / -41; `python -m fnn.frequency_response`).  The torque limit at
# hover (~80 rad/s^2) is below out_max.  Yaw w_n = 5 rad/s, as the on-board PID's.
onboard:
  rate_hz: 250
  motor_tau_c_s: 0.03
  loops:
    roll:   {kp: 256.0, kd: 26.0, ki: 80.0, out_max: 120.0, e_scale: 0.5, e_dot_scale: 6.0, i_scale: 0.1, i_max: 0.3, i_error_max: 0.2}
    pitch:  {kp: 256.0, kd: 26.0, ki: 80.0, out_max: 120.0, e_scale: 0.5, e_dot_scale: 6.0, i_scale: 0.1, i_max: 0.3, i_error_max: 0.2}
    yaw:    {kp: 25.0, kd: 10.0, ki: 5.0, out_max: 10.0, e_scale: 1.0, e_dot_scale: 3.0, i_scale: 0.5, i_max: 1.0, i_error_max: 0.3}
# On-line adaptation (fnn/adaptation.py, AdaptationConfig).  error_gain: the normalised (e, ė)
# are multiplied by it before the Table 7-1 inference; at 1 a well-tracking loop's errors
# (~1e-2 of their scales) never left the ZO cell, so adapting and static flights were equal.
adaptation:
  error_gain: 20.0
