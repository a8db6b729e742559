"""Running plans on a head: the session, the fixed-rate control loop, stop signals, traces."""
