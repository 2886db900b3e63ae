# usb-radio-20ms (THE DEFAULT): the seed's section 8.6 test-bed.  "During the sample period of
# 20 ms the sensors are sampled on the quad-rotor, the data is sent over radio to the ground
# station and then through USB", and the commands go back the same way.
#
# Model: an XBee-class 802.15.4 radio (250 kbps RF, half duplex: both directions share the
# airtime) behind a USB serial bridge at 921600 baud.  Per frame the air carries
# frame_overhead_bytes = 19 of PHY/MAC framing (preamble, SFD, length, MAC header, FCS).
# latency_ms = 5 is the fixed part: USB serial at 921600 baud (~0.4 ms for 40 B), the USB
# 1 ms polling frame, radio processing and the S-function hand-over; jitter_ms = 1 adds
# U(0, 1 ms).  One way, a 40-byte ATTITUDE takes 59 B * 8 / 250 kbps = 1.89 ms of air + 5 ms
# (+ up to 1 ms), i.e. 6.9..7.9 ms; the second telemetry frame of a tick queues behind the
# first (9.8 ms worst case); a 51-byte SET_ATTITUDE_TARGET up takes 2.24 + 5 (+1) ms.
# Sensor -> GCS -> command therefore closes in at most ~18 ms, inside the 20 ms period.
# 50 Hz ATTITUDE + LOCAL_POSITION_NED down and SET_ATTITUDE_TARGET up use
# (2*59 + 70) B * 50 Hz * 8 = 75 kbps, 30 % of the 250 kbps channel: no standing queue.
# queue_frames = 64 per direction bounds the radio's buffer.  No loss.
name: usb-radio-20ms
description: Seed section 8.6 test-bed, XBee 250 kbps radio behind USB serial, round trip < 20 ms.
duplex: half
both:
  latency_ms: 5.0
  jitter_ms: 1.0
  bandwidth_bps: 250000
  bits_per_byte: 8
  frame_overhead_bytes: 19
  queue_frames: 64
