"""The zeroing neural network both ZNN controllers share (no FMI here)."""
