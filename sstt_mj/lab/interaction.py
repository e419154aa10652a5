"""Linear analysis of the substructured test with the actuator on its moving floor.

The paper designs its force loop on Eqn 3.1, identified with the cylinder on a fixed base.
In the test the cylinder sits on floor i, so the loop that decides stability is larger:

    experimental floors 1..i (table at rest) <- f_m -- actuator (hydraulic, linearised,
    with the floor's velocity as its second input) <- u -- controller (Eqn 3.2) on
    (reference - load cell), plus the floor-velocity compensation g v_i when configured
    (the load cell in the rod reads the rod force; floor i also takes the guides'
    friction, docs/hydraulics.md);
    reference = base shear of the computational floors driven by floor i's absolute
    acceleration, one structural step late and held over the step (a Pade approximant of
    the mean lag, :func:`effective_lag_s`).

:func:`coupled_system` builds that loop from a :class:`~sstt_mj.config.RunConfig` with
python-control (``interconnect``), :func:`least_damped` finds the pole that decides it.
The same function closes the loop around the transfer-function actuator (its closed force
loop as a block, no floor input: its force does not feel the motion) or an ideal interface
(force = reference; with no lag the poles are the entire building's, which the tests check).
The linearisation is about rest at mid-stroke (:func:`~sstt_mj.experimental.hydraulic.
linearized`); it says whether small motions grow, not how far a saturated valve or the end
stops let them go.
"""

from __future__ import annotations

import warnings

import control as ct
import numpy as np

from sstt_mj.config import RunConfig

PADE_ORDER = 3
"""Order of the Pade approximant of the structural step's lag (1 ms): its phase is exact
to 1e-4 rad up to 40 Hz, beyond every mode that matters here."""


def _named(sys, inputs, outputs, name):
    return ct.ss(sys.A, sys.B, sys.C, sys.D, inputs=inputs, outputs=outputs, name=name)


def _floors(sub):
    """Floors 1..i relative to the table at rest: input f_m, outputs v_i and a_i."""
    n = sub.ndof
    Mi = np.linalg.inv(sub.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ sub.K, -Mi @ sub.C]])
    e = np.zeros(n)
    e[-1] = 1.0
    B = np.concatenate([np.zeros(n), Mi @ e])[:, None]
    C = np.vstack([np.eye(2 * n)[2 * n - 1], A[2 * n - 1]])
    D = np.array([[0.0], [B[2 * n - 1, 0]]])
    return ct.ss(A, B, C, D, inputs=["f"], outputs=["vi", "ai"], name="floors")


def _upper(sub):
    """Computational floors relative to floor i, driven by a_i; output its base shear."""
    n = sub.ndof
    Mi = np.linalg.inv(sub.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ sub.K, -Mi @ sub.C]])
    B = np.concatenate([np.zeros(n), -np.ones(n)])[:, None]
    C = np.zeros((1, 2 * n))
    C[0, 0], C[0, n] = sub.base_story_stiffness, sub.base_story_damping
    return ct.ss(A, B, C, np.zeros((1, 1)), inputs=["ai"], outputs=["R"], name="upper")


def effective_lag_s(cfg: RunConfig) -> float:
    """The lag of the reference behind the base shear in continuous time [s]: the
    reference held over step ``n -> n+1`` is the base shear of ``t_{n+1-d}`` (``d =
    interface.delay_steps``), a zero-order hold of a signal ``d`` steps old, whose mean lag
    is ``(d - 1/2) dt`` (0 for the exact coupling, ``d = 0``)."""
    d = cfg.interface.delay_steps
    return (d - 0.5) * cfg.integration.dt_s if d else 0.0


def coupled_system(cfg: RunConfig, computational: bool = True, lag_s: float | None = None,
                   output: str = "floor", design: bool = False):
    """The linearised test of ``cfg`` as one python-control system (input: an extra
    reference force ``r_ext`` [N]; output: ``f_m`` [N]).

    ``computational=False`` cuts the computational floors out (the force loop on the free
    floor alone, the reference only ``r_ext``); ``lag_s`` replaces the structural step's lag
    (default: :func:`effective_lag_s`; 0 for none). ``output``: "floor", the force on floor
    i, or "cell", the load cell the controller reads (the same for the transfer function).
    ``design``: the hydraulic actuator as the designer knows it
    (:func:`sstt_mj.assemble.design_hydraulic_parameters`, without the configured
    perturbations) instead of the plant as configured.
    """
    if output not in ("floor", "cell"):
        raise ValueError(f"output must be 'floor' or 'cell', got {output!r}")
    from sstt_mj.assemble import (building_from, controller_model,
                                  design_hydraulic_parameters, hydraulic_parameters,
                                  interaction_gain, plant_model)
    from sstt_mj.experimental.hydraulic import linearized

    building = building_from(cfg)
    if any(y is not None for y in building.yielding):
        raise ValueError("the linear analysis needs elastic stories (a Bouc-Wen story yields)")
    exp, comp = building.split(cfg.structure.split_floor)
    blocks = [_floors(exp)]
    if cfg.interface.model == "ideal":
        blocks.append(ct.ss([], [], [], [[1.0]], inputs=["r"], outputs=["f"], name="act"))
        output = "floor"
    elif cfg.actuator.model == "hydraulic":
        # the floor takes f_m (guides' friction included), the load cell in the rod reads
        # the rod force: the controller's measurement y
        p = design_hydraulic_parameters(cfg) if design else hydraulic_parameters(cfg)
        floor, cell = (linearized(p, cfg.cms.mass_kg, output=o, floor_input=True)
                       for o in ("floor", "cell"))
        # third output: the stroke rate v_rel = v_mass - v_i (the fifth state less v_i)
        vrel_c, vrel_d = np.zeros((1, floor.nstates)), np.array([[0.0, -1.0]])
        vrel_c[0, 4] = 1.0
        lin = ct.ss(floor.A, floor.B, np.vstack([floor.C, cell.C, vrel_c]),
                    np.vstack([floor.D, cell.D, vrel_d]))
        blocks.append(_named(lin, ["u", "vi"], ["f", "y", "vrel"], "act"))
        blocks.append(_named(ct.tf2ss(controller_model(cfg)), ["e"], ["uc"], "controller"))
        g = interaction_gain(cfg) if cfg.compensator.interaction != "none" else 0.0
        b = cfg.compensator.guide_friction_n_s_m   # fed forward: tracks r - b v_rel
        blocks += [ct.summing_junction(inputs=["uc", "gv"], output="u", name="valve"),
                   ct.ss([], [], [], [[g]], inputs=["vi"], outputs=["gv"], name="g"),
                   ct.ss([], [], [], [[b]], inputs=["vrel"], outputs=["bv"], name="b"),
                   ct.summing_junction(inputs=["r", "-y", "-bv"], output="e", name="error")]
    else:   # the transfer function: the closed force loop, deaf to the floor's motion
        T = ct.feedback(plant_model(cfg) * controller_model(cfg), 1)
        blocks.append(_named(ct.tf2ss(T), ["r"], ["f"], "act"))
        output = "floor"
    blocks.append(ct.summing_junction(inputs=["r_ext", "rd"], output="r", name="reference"))
    if lag_s is None:
        lag_s = effective_lag_s(cfg)
    if computational:
        blocks.append(_upper(comp))
        if lag_s > 0:
            num, den = ct.pade(lag_s, PADE_ORDER)
            blocks.append(_named(ct.tf2ss(ct.tf(num, den)), ["R"], ["rd"], "lag"))
        else:
            blocks.append(ct.ss([], [], [], [[1.0]], inputs=["R"], outputs=["rd"], name="lag"))
    else:
        blocks.append(ct.ss([], [], [], [[0.0]], inputs=["ai"], outputs=["rd"], name="lag"))
    with warnings.catch_warnings():   # v_i or a_i unused in some variants: intended
        warnings.simplefilter("ignore", UserWarning)
        return ct.interconnect(blocks, inplist=["r_ext"],
                               outlist=["f" if output == "floor" else "y"])


def least_damped(poles, min_hz: float = 0.05) -> dict:
    """The pole with the largest real part among those above ``min_hz`` (the integrator
    and the slow drift of the free mass sit at the origin and say nothing about stability
    of the motion), and whether every pole is in the closed left half-plane."""
    poles = np.asarray(poles)
    osc = poles[np.abs(poles.imag) / (2 * np.pi) >= min_hz]
    p = osc[np.argmax(osc.real)] if len(osc) else poles[np.argmax(poles.real)]
    return {"growth_per_s": float(p.real), "frequency_hz": float(abs(p.imag) / (2 * np.pi)),
            "damping_ratio": float(-p.real / abs(p)) if abs(p) else 0.0,
            "stable": bool(np.max(poles.real) <= 1e-6 * max(1.0, np.max(np.abs(poles))))}


def analyse(cfg: RunConfig) -> dict:
    """The least-damped pole of the force loop on the free floor and of the whole test."""
    out = {}
    for name, comp in (("force_loop_on_free_floor", False), ("substructured_test", True)):
        sys = coupled_system(cfg, computational=comp)
        out[name] = least_damped(np.linalg.eigvals(sys.A))
    return out
