# The link-latency study (docs/RESULTS.md, "Link-latency study"; docs/SWEEPS.md for the schema).
# Round-trip latency 0..300 ms (split evenly over up- and downlink) on the seed's USB/XBee
# test-bed link, per-direction jitter U(0, 0) or U(0, 5 ms), the three ground controllers in
# both off-board modes, on the constant and the gusty crosswind missions, three seeds, and the
# estimator's forward prediction by the known latency on and off.
# 13 x 2 x 3 x 2 x 2 x 2 x 3 = 1872 runs; `--only controller=pid` flies the PID part (624).
name: latency-study
description: Largest round-trip latency each controller and mode still flies, vs the linear model.
missions: [thesis-constant-crosswind, thesis-gusty-crosswind]
controllers: [pid, fnn-static, fnn]
modes: [offboard-motors, offboard-attitude]
plants: [full]
links: [usb-radio-20ms]
latency_ms: {start: 0, stop: 300, num: 13}   # round trip: 0, 25, ..., 300 ms
jitter_ms: [0, 5]
predict: [true, false]
seeds: [0, 1, 2]
