"""The building: shear-building matrices, Newmark integration and the entire-structure reference."""
