"""Running plans on a head: the session, the fixed-rate control loop, stop signals, traces, and the
sim factory (the one place the port `sim` becomes an emulator)."""
