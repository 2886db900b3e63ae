"""Transports, the link emulator, MAVLink encoding, frame conventions and zenoh sessions.

``links`` imports none of the project's other packages; it is the only one that imports pymavlink.
"""
