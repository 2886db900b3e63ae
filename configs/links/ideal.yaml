# ideal: a perfect link.  No latency, no jitter, no loss, unlimited bandwidth, no queue.
# Every frame is delivered at the instant it is submitted, in order.  Use it to separate the
# controller's behaviour from the link's.
name: ideal
description: Perfect link, no impairment.
duplex: full
both: {}
