"""Physical constants shared by every part."""

G = 9.80665
"""Standard gravity in m/s^2 (the factor between records in g and SI)."""
