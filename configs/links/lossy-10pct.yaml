# lossy-10pct: the default usb-radio-20ms link with 10 % independent random frame loss in each
# direction (Bernoulli per frame, no bursts).  Lost frames still use their airtime.
name: lossy-10pct
description: usb-radio-20ms with 10 % random loss each way.
duplex: half
both:
  latency_ms: 5.0
  jitter_ms: 1.0
  loss: 0.10
  bandwidth_bps: 250000
  bits_per_byte: 8
  frame_overhead_bytes: 19
  queue_frames: 64
