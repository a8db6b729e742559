"""Motion planning, pure (no I/O, no clock): targets, time scaling and the move planner."""
