"""The SITL vehicle: the seed's analytical model, a full 6-DOF model, wind, sensors and firmware.

``sitl_plant`` imports neither ``fnn`` nor ``gcs``.
"""
