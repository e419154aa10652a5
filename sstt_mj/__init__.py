"""sstt_mj: a virtual lab for substructure shake table tests with inertial force control."""

__version__ = "0.1.0"

G = 9.80665
"""Standard gravity in m/s^2 (the factor between records in g and SI)."""
