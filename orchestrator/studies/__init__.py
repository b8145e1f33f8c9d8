"""Studies built from many runs: parameter sweeps, the paper reproduction and the
controller x plant comparison."""
