"""The coupling of the two substructures: the 4 kHz force loop, the structural-step loop and the one-sample-at-a-time loop."""
