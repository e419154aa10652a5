"""The identified actuator (Eqn 3.1) and the force controller (Eqn 3.2) of Stehman & Nakata.

Both are python-control transfer functions in SI-like lab units: valve command [V] to
measured force [N] for the plant, force error [N] to valve command [V] for the controller
(the paper gives no units; these are the usual ones of a servo-valve force loop).

The garbled coefficient
-----------------------
Eqn 3.2's denominator is printed ``s^4 + 3.440e2 s^3 + 53394e4 s^2 + 7.956e5 s``. Read
literally (``5.3394e8``) the closed loop is stable but its gain is below -45 dB from 0.5 Hz
up, so it tracks nothing; read as ``5.3394e4`` (the ``e4`` written twice) the loop tracks
with unit DC gain, which is what a "stabilising force feedback controller" must do. The
corrected reading is the default (``reading="corrected"``); ``reading="literal"`` gives the
printed number, and :func:`controller_tf` takes any other denominator a user wants to try.
`sstt design` prints what each reading really gives beside the paper's claims.
"""

from __future__ import annotations

import control as ct

PLANT_NUM = (-1.883e12, -4.275e14, -4.087e15)
PLANT_DEN = (1.0, 775.3, 5.794e5, 2.168e8, 5.427e10, 8.812e12, 8.929e14)
CONTROLLER_NUM = (-0.4, -96.1, -2.635e4, -4.281e6)
CONTROLLER_DEN_LITERAL = (1.0, 3.440e2, 53394e4, 7.956e5, 0.0)
CONTROLLER_DEN_CORRECTED = (1.0, 3.440e2, 5.3394e4, 7.956e5, 0.0)
READINGS = {"corrected": CONTROLLER_DEN_CORRECTED, "literal": CONTROLLER_DEN_LITERAL}

CMS_MASS_KG = 52.7
"""Mass on the piston of the Shore Western 911D (paper Section 3.3)."""
STROKE_LIMIT_M = 0.078
"""Actuator stroke, +-78 mm (paper Section 3.3)."""
FORCE_CAPACITY_N = 24.5e3
"""Dynamic force capacity, 24.5 kN (paper Section 3.3)."""
CONTROL_RATE_HZ = 4000.0
"""Rate of the real-time force loop (LabVIEW RT at 4 kHz, paper Section 5)."""


def plant_tf(num=PLANT_NUM, den=PLANT_DEN) -> ct.TransferFunction:
    """Eqn 3.1: valve command to measured force, identified with the mass on a fixed base."""
    return ct.tf(list(num), list(den), name="H_fc", inputs="valve", outputs="force")


def controller_tf(reading: str = "corrected", num=CONTROLLER_NUM, den=None) -> ct.TransferFunction:
    """Eqn 3.2: force error to valve command.

    Parameters
    ----------
    reading : {"corrected", "literal"}
        Which reading of the garbled ``53394e4`` coefficient (see module docstring).
        Ignored when ``den`` is given.
    num, den : sequence of float, optional
        Coefficients (highest power first) to use instead of the paper's.
    """
    if den is None:
        if reading not in READINGS:
            raise ValueError(f"reading must be one of {sorted(READINGS)}, got {reading!r}")
        den = READINGS[reading]
    return ct.tf(list(num), list(den), name="H_C", inputs="error", outputs="valve")


def closed_loop_tf(plant: ct.TransferFunction, controller: ct.TransferFunction):
    """Reference force to measured force, ``PC / (1 + PC)`` (negative feedback)."""
    return ct.feedback(plant * controller, 1)
