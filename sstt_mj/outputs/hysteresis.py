"""Force-drift loops of the yielding stories, from a run's saved histories.

The drifts are the differences of the floor displacements ``u`` (story 1: floor 1 against
the table); the restoring force is not recorded in the histories but recomputed along each
drift history with the story's own Bouc-Wen law by
:func:`~sstt_mj.structure.bouc_wen.story_hysteresis`, the integrator's update of ``z``
(the law is rate-independent, so this is the force the Newmark step had). It is the
spring force ``alpha k0 x + (1 - alpha) k0 x_y z``, without the story's dashpot. The
summary's ``yielding`` block (:func:`sstt_mj.assemble.yielding_summary`) is computed from
the same samples by the same function, so the figure, the replay and the summary agree.
"""

from __future__ import annotations

import numpy as np


def story_loops(cfg, u, entire_u) -> list[dict]:
    """One entry per yielding story of ``cfg``'s building (an empty list for none):
    ``story`` (1-based), ``yield_drift_m``, ``yield_force_n``, ``post_yield_ratio``,
    ``k0_n_per_m`` and, for ``"test"`` (the substructured test, ``u``) and ``"entire"``
    (the reference, ``entire_u``), ``{"drift": [m], "force": [N]}`` over the samples."""
    from sstt_mj.assemble import building_from
    from sstt_mj.structure.bouc_wen import story_hysteresis

    building = building_from(cfg)
    if not building.yielding:
        return []
    out = {}
    for label, disp in (("test", u), ("entire", entire_u)):
        drifts = np.diff(np.asarray(disp, dtype=float), axis=1, prepend=0.0)
        for r in story_hysteresis(building.stiffnesses, building.yielding, drifts):
            if r is None:
                continue
            j = r["story"]
            p = building.yielding[j - 1]
            k0 = float(building.stiffnesses[j - 1])
            entry = out.setdefault(j, {"story": j, "yield_drift_m": p.yield_drift,
                                       "yield_force_n": k0 * p.yield_drift,
                                       "post_yield_ratio": p.post_yield_ratio,
                                       "k0_n_per_m": k0})
            entry[label] = {"drift": r["drift"], "force": r["force"]}
    return [out[j] for j in sorted(out)]


def loop_area(drift, force) -> float:
    """Trapezoid of ``force d drift`` over the samples [J]: the work done on the story."""
    drift, force = np.asarray(drift, float), np.asarray(force, float)
    return float(np.sum(0.5 * (force[1:] + force[:-1]) * np.diff(drift)))
