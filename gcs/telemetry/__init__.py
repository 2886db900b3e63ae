"""Telemetry over zenoh: the publisher the flight loop enqueues into (``publisher``) and the
monitor that reads it back (``monitor``)."""
