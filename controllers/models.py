"""Plant and controller models of a force loop as python-control transfer functions.

The units are those of a servo-valve force loop: valve command [V] to measured force [N]
for the plant, force error [N] to valve command [V] for the controller. Nothing here knows
a particular rig: the paper's coefficients are in :mod:`sstt_mj.paper_case`.
"""

from __future__ import annotations

import control as ct


def plant_tf(num, den) -> ct.TransferFunction:
    """Valve command to measured force, from coefficients (highest power first)."""
    return ct.tf(list(num), list(den), name="H_fc", inputs="valve", outputs="force")


def controller_tf(num, den) -> ct.TransferFunction:
    """Force error to valve command, from coefficients (highest power first)."""
    return ct.tf(list(num), list(den), name="H_C", inputs="error", outputs="valve")


def closed_loop_tf(plant, controller):
    """Reference force to measured force, ``PC / (1 + PC)`` (negative feedback)."""
    return ct.feedback(plant * controller, 1)
