"""Studies of many grasps: comparisons of contact sets, sweeps, optimisation. They take objects, never files."""
