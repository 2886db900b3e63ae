"""The ground station proper: mission, station, estimator, trajectory and a one-shot MAVLink
client.  It sees only MAVLink frames and never imports the plant (``sitl_plant``) beyond the
shared setpoint and parameter types."""
