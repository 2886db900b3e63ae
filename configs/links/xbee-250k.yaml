# xbee-250k: the bare XBee / 802.15.4 radio hop, without the USB bridge of usb-radio-20ms.
# 250 kbps RF, half duplex (one shared channel), 19 bytes of PHY/MAC framing per frame,
# 2 ms fixed processing latency + U(0, 1 ms) jitter, 0.5 % independent frame loss each way
# (packet error rate at moderate range with MAC retries exhausted), a 64-frame buffer.
name: xbee-250k
description: XBee 250 kbps radio hop, half duplex, light loss.
duplex: half
both:
  latency_ms: 2.0
  jitter_ms: 1.0
  loss: 0.005
  bandwidth_bps: 250000
  bits_per_byte: 8
  frame_overhead_bytes: 19
  queue_frames: 64
