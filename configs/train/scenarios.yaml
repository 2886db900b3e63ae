# The training scenario distribution (fnn/scenarios.py, issue 11): what `gcs train` tunes both
# `pid-tuned` and the closed-loop fuzzy-neural controller on.  Every number is drawn from the
# seed below; the evaluation missions (the seed thesis's 11 and configs/missions/test-*.yaml,
# drawn once from `test_seed`) are never flown while tuning.
#
# A scenario: take off to takeoff_alt_m, settle, one straight leg of random direction and speed
# with a climb, hold, land; a steady wind of random speed and direction arriving after
# wind_delay_s of the leg, with Gaussian or Dryden gusts (or none); and the run's variations the
# controller is not told about: the link's round trip, the mass, one weak motor, sensor noise.
seed: 0
count: 16                       # scenarios in the training pool
test_seed: 1                    # the test missions (configs/missions/test-*.yaml)
test_count: 6
takeoff_alt_m: [1.0, 2.0]
takeoff_speed_mps: 1.0
hover_settle_s: 1.0
leg_speed_mps: [1.0, 15.0]
leg_cruise_s: [3.0, 5.0]        # time at speed (the leg is speed x this long)
climb_m: [-1.0, 1.5]            # up positive (NED down decreases)
hold_s: 2.0
steady_wind_mps: [0.0, 8.0]     # any horizontal direction
wind_delay_s: [0.0, 2.0]
gust_none_fraction: 0.2
gust_gaussian_fraction: 0.4     # the rest: Dryden
gaussian_sigma_mps: [0.2, 1.5]
dryden_mean_wind_6m_mps: [2.0, 10.0]
round_trip_latency_ms: [0.0, 60.0]
mass_scale: [0.8, 1.3]
weak_motor_probability: 0.5
weak_motor_factor: [0.8, 1.0]
sensor_noise: true
