"""Every number of the paper case, once, with the section of the paper it comes from.

The paper and the method are in ``docs/method.md`` (its full citation is there, once); this
module holds the numbers. Everything else in sstt_mj that needs one imports it from here:
the configuration defaults (:mod:`sstt_mj.config`), the shear building's defaults
(:mod:`sstt_mj.structure.building`), the bridge's safety limits and DAQ defaults.
``assets/mjcf/rig.xml`` is the paper case as shipped and holds the same values (a test
checks it; the rig overwrites them from the configuration). The package :mod:`controllers`
holds no paper numbers: it is given plants and controllers.
"""

from __future__ import annotations

from controllers.models import controller_tf as _controller_tf
from controllers.models import plant_tf as _plant_tf

# ---- the building (Section 4) ------------------------------------------------------------------
FLOORS = 6
"""Stories of the shear building, ``n``."""
SPLIT_FLOOR = 2
"""Top experimental floor ``i``: floors 1..2 on the table, 3..6 computed."""
FLOOR_MASS_KG = 35.0
"""Mass of every floor [kg]."""
FIRST_FREQUENCY_HZ = 2.5
"""First natural frequency of the building on a fixed base [Hz]; the uniform story
stiffness is chosen to give it."""
DAMPING_RATIO = 0.05
"""Damping ratio [-]. The paper gives no damping model; sstt_mj's default is story dashpots
proportional to story stiffness, 5 % in mode 1 (``docs/method.md``, "Damping")."""

# ---- integration (Section 4) ---------------------------------------------------------------------
DT_S = 1.0e-3
"""Structural step [s] of both substructures."""
NEWMARK_GAMMA = 0.5
NEWMARK_BETA = 1.0 / 6.0
"""Newmark's linear-acceleration method (conditionally stable: ``dt <= 0.551 T_min``)."""
CONTROL_RATE_HZ = 4000.0
"""Rate of the real-time force loop (LabVIEW Real-Time at 4 kHz, Section 5)."""
SUBSTEPS = 4
"""Physics and controller samples per structural step: ``CONTROL_RATE_HZ * DT_S``."""
BASE_SHEAR_DELAY_STEPS = 1
"""Structural steps between computing the base shear and applying it (Section 3.2)."""

# ---- the controlled-mass system (Section 3.3) -----------------------------------------------------
CMS_MASS_KG = 52.7
"""Mass on the piston of the Shore Western 911D actuator [kg]."""
STROKE_LIMIT_M = 0.078
"""Actuator stroke, +-78 mm."""
FORCE_CAPACITY_N = 24.5e3
"""Dynamic force capacity, 24.5 kN."""

# ---- Eqn 3.1: the identified actuator, valve command [V] to measured force [N] ----------------------
PLANT_NUM = (-1.883e12, -4.275e14, -4.087e15)
PLANT_DEN = (1.0, 775.3, 5.794e5, 2.168e8, 5.427e10, 8.812e12, 8.929e14)

# ---- Eqn 3.2: the force controller, force error [N] to valve command [V] ---------------------------
CONTROLLER_NUM = (-0.4, -96.1, -2.635e4, -4.281e6)
CONTROLLER_DEN_LITERAL = (1.0, 3.440e2, 53394e4, 7.956e5, 0.0)
"""The denominator as printed (``53394e4`` = 5.3394e8): a stable loop that tracks nothing."""
CONTROLLER_DEN_CORRECTED = (1.0, 3.440e2, 5.3394e4, 7.956e5, 0.0)
"""The denominator with the garbled coefficient read as 5.3394e4 (the ``e4`` written twice):
the loop tracks with unit DC gain. sstt_mj's default reading."""
READINGS = {"corrected": CONTROLLER_DEN_CORRECTED, "literal": CONTROLLER_DEN_LITERAL}
CLAIMED_BANDWIDTH_HZ = 20.0
"""The closed loop's "effective bandwidth" the paper states (its Fig. 4)."""
CLAIMED_MINIMAL_LAG_UP_TO_HZ = 10.0
"""The paper's "minimal phase lag up to 10 Hz" (its Fig. 4)."""

# ---- the ground motion and the results (Sections 4 and 5) -------------------------------------------
TARGET_PGA_G = 0.5
"""1999 Chi-Chi record scaled to this peak ground acceleration [g] (station not named)."""
TOP_FLOOR_RMS_ERROR_PERCENT = {"displacement": 9.59, "velocity": 10.08, "acceleration": 9.64}
"""Eqn 4.1 between the entire and the substructured responses of the 6th floor, with the
paper's controlled-mass model."""
FORCE_TEST_AMPLITUDE_N = 89.0
FORCE_TEST_FREQUENCY_HZ = 6.0
"""The force-tracking test of Section 5 (its Fig. 7): an 89 N, 6 Hz sine reference."""


def plant_tf():
    """Eqn 3.1 as a python-control transfer function (valve command to measured force)."""
    return _plant_tf(PLANT_NUM, PLANT_DEN)


def controller_tf(reading: str = "corrected", den=None):
    """Eqn 3.2 as a python-control transfer function (force error to valve command).

    ``reading`` picks the denominator ("corrected" or "literal"); ``den`` replaces it.
    """
    if den is None:
        if reading not in READINGS:
            raise ValueError(f"reading must be one of {sorted(READINGS)}, got {reading!r}")
        den = READINGS[reading]
    return _controller_tf(CONTROLLER_NUM, den)
