"""The co-simulation core: units (FMU or in-process), the lockstep master, scenarios and
their checks, and the model-free J(0) calibration. Nothing here writes files or logs."""
