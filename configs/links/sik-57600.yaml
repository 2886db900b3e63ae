# sik-57600: a 3DR SiK telemetry radio pair on a 57600-baud serial port.
# 57600 baud 8N1 is 10 line bits per byte = 5760 B/s.  The radio is half-duplex TDM, so the
# model is a SHARED AIRTIME budget: duplex half, one 5760 B/s channel that both directions
# queue on in submission order (the air rate of 64 kbps minus TDM guard times and headers is
# no faster than the serial port, so the serial rate is the budget).
# A 50 Hz loop does not fit: ATTITUDE + LOCAL_POSITION_NED at 50 Hz is 4000 B/s down,
# SET_ATTITUDE_TARGET (51 B) at 50 Hz is 2550 B/s up, 6550 B/s > 5760 B/s.  The queues grow
# and, at queue_frames = 32 per direction (the radio's serial buffer), frames are dropped.
# Fixed latency 15 ms (radio processing, ECC-less framing, serial buffering) plus U(0, 10 ms)
# jitter for the wait for the TDM slot.
name: sik-57600
description: SiK 57600-baud radio, half-duplex shared airtime 5760 B/s; a 50 Hz loop overloads it.
duplex: half
both:
  latency_ms: 15.0
  jitter_ms: 10.0
  bandwidth_bps: 57600
  bits_per_byte: 10
  frame_overhead_bytes: 0
  queue_frames: 32
