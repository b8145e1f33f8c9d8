"""Units of the 5-DOF task-space pose [x, y, z, alpha1, alpha2] (Eqs. 1, 14-15) and its
rates, shared by every model that reads or writes a pose (plant, path, controllers, noise)."""

PA_UNITS = ("m", "m", "m", "rad", "rad")
PA_DOT_UNITS = ("m/s", "m/s", "m/s", "rad/s", "rad/s")
PA_DDOT_UNITS = ("m/s2", "m/s2", "m/s2", "rad/s2", "rad/s2")
