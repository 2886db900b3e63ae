# outage-500ms: the default usb-radio-20ms link with one 500 ms outage in both directions,
# starting 5 s after the link starts (link time: sim time under SimClock, time since the relay
# started under the wall clock).  `gcs link --outage-at SECONDS` moves it.  A frame is dropped
# when its lifetime [submit, due] meets the window [start, start + 0.5 s): nothing is
# delivered in the window and nothing submitted in it arrives.
name: outage-500ms
description: usb-radio-20ms with a 500 ms outage at t = 5 s (both directions).
duplex: half
both:
  latency_ms: 5.0
  jitter_ms: 1.0
  bandwidth_bps: 250000
  bits_per_byte: 8
  frame_overhead_bytes: 19
  queue_frames: 64
  outages:
    - {start_s: 5.0, duration_s: 0.5}
