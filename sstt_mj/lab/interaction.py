"""Linear analysis of the substructured test with the actuator on its moving floor.

The model is :mod:`sstt_mj.coupling.linear`; :func:`sstt_mj.assemble.linear_test` builds it
from a configuration. :func:`analyse` gives the least-damped pole of the force loop on the
free floor and of the whole test (docs/hydraulics.md, "The actuator on its moving floor").
"""

from __future__ import annotations

import numpy as np

from sstt_mj.assemble import linear_test as coupled_system
from sstt_mj.config import RunConfig
from sstt_mj.coupling.linear import least_damped

__all__ = ["analyse", "coupled_system", "least_damped"]


def analyse(cfg: RunConfig) -> dict:
    """The least-damped pole of the force loop on the free floor and of the whole test."""
    out = {}
    for name, comp in (("force_loop_on_free_floor", False), ("substructured_test", True)):
        sys = coupled_system(cfg, computational=comp)
        out[name] = least_damped(np.linalg.eigvals(sys.A))
    return out
