# The seed's quad-rotor (Table 4-1 of the thesis), units in every name.
# Motor numbering as the seed's: 1 front, 2 left, 3 rear, 4 right.
name: poyi2014
mass_kg: 0.65
arm_length_m: 0.19
inertia_xx_kg_m2: 0.0075
inertia_yy_kg_m2: 0.0075
inertia_zz_kg_m2: 0.013
propeller_radius_m: 0.16
figure_of_merit: 0.5
rotor_inertia_kg_m2: 6.0e-5
motor_resistance_ohm: 0.6
motor_speed_constant_v_s_per_rad: 0.0015     # k_e
motor_torque_constant_n_m_per_a: 0.0056      # k_q
motor_efficiency: 0.75                        # eta
thrust_torque_constant_n_s2: 0.01             # k_t (Table 4-1 calls it "torque constant")
gravity_mps2: 9.81
rotor_drag_coefficient_n_m_s2: 7.5e-7         # D, rotor drag torque D * Omega^2 (3-64)
air_density_kg_m3: 1.1

# Section 8.0: rotor speed saturation.  Supply: a 3S pack.
max_motor_speed_rad_s: 380.0
max_motor_voltage_v: 12.6

# Spin directions seen from above (full model only).  The seed (section 1.3) has
# front-1 and rear-3 counter-clockwise, left-2 and right-4 clockwise.
rotor_spin_ccw: [true, false, true, false]

# Body drag (3-38), applied per NED axis to the air-relative velocity.
# Calibrated so that a 15 m/s still-air cruise needs 23 deg of pitch (appendix E):
#   thrust balances weight vertically and drag horizontally, so
#   m g tan(23 deg) = 1/2 rho (C_D A) v^2
#   C_D A = 2 * 0.65 * 9.81 * tan(23 deg) / (1.1 * 15^2) = 0.021873 m^2
# tests/test_plant.py flies that cruise on the full model and checks the pitch.
drag_area_horizontal_m2: 0.021873
# Vertical: the same flat-plate estimate (no seed figure exists for it).
drag_area_vertical_m2: 0.021873

# Thrust law of the full model: "seed-static" is F(Omega) = 2 rho A (f eta k_t/k_q)^2 V_ss(Omega)^2,
# the seed's own curve (Table 6-1's Simulink column); "kf-omega2" is F = k_F Omega^2 with
# k_F matched at hover (it roughly halves the differential-thrust gain).
thrust_law: seed-static
# Axial inflow (momentum theory, constant power): T = T0 (1 - V_c / (3 v_h)), full model only.
axial_inflow: true
