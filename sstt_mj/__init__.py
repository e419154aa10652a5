"""sstt_mj: a virtual lab for substructure shake table tests with inertial force control."""

__version__ = "0.1.0"

from sstt_mj.units import G  # noqa: F401  (standard gravity, m/s^2)
