"""Force controllers of the controlled-mass system, shared by simulation and the real rig."""
