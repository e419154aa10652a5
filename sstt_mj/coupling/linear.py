"""The linear model of the substructured test with the actuator on its moving floor.

The paper designs its force loop on Eqn 3.1, identified with the cylinder on a fixed base.
In the test the cylinder sits on floor i, so the loop that decides stability is larger:

    experimental floors 1..i (table at rest) <- f_m -- actuator (hydraulic, linearised,
    with the floor's velocity as its second input) <- u -- controller on (reference - load
    cell - b v_rel), plus the floor-velocity compensation g v_i (the load cell in the rod
    reads the rod force; floor i also takes the guides' friction, docs/hydraulics.md);
    reference = base shear of the computational floors driven by floor i's absolute
    acceleration, one structural step late and held over the step (a Pade approximant of
    the mean lag, :func:`effective_lag_s`).

:func:`coupled_system` builds that loop from physical parts with python-control
(``interconnect``); :func:`least_damped` finds the pole that decides it. The actuator is one
of :class:`IdealInterface` (force = reference; with no lag the poles are the entire
building's, which the tests check), :class:`ClosedForceLoop` (the transfer-function
actuator's closed loop as a block, deaf to the floor's motion) or
:class:`HydraulicForceLoop` (the linearised hydraulic actuator about rest at mid-stroke,
:func:`~sstt_mj.experimental.hydraulic.linearized`: it says whether small motions grow,
not how far a saturated valve or the end stops let them go). No configuration is read
here: :func:`sstt_mj.assemble.linear_test` builds the parts from one.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import control as ct
import numpy as np

PADE_ORDER = 3
"""Order of the Pade approximant of the structural step's lag (1 ms): its phase is exact
to 1e-4 rad up to 40 Hz, beyond every mode that matters here."""


@dataclass(frozen=True)
class IdealInterface:
    """The force on floor i is the reference."""


@dataclass(frozen=True)
class ClosedForceLoop:
    """A force loop whose force does not feel the floor: reference to force ``T``."""
    closed_loop: object


@dataclass(frozen=True)
class HydraulicForceLoop:
    """The hydraulic actuator on floor i under a controller.

    ``params`` (:class:`~sstt_mj.experimental.hydraulic.HydraulicParameters`), the
    controlled ``mass`` [kg], the ``controller`` (continuous LTI, force error to command),
    the floor-velocity ``gain`` [command unit per m/s] and the guides' friction fed forward
    ``friction_n_s_m`` [N s/m]."""
    params: object
    mass: float
    controller: object
    gain: float = 0.0
    friction_n_s_m: float = 0.0


def effective_lag_s(delay_steps: int, dt: float) -> float:
    """The lag of the reference behind the base shear in continuous time [s]: the
    reference held over step ``n -> n+1`` is the base shear of ``t_{n+1-d}`` (``d`` the
    delay in steps), a zero-order hold of a signal ``d`` steps old, whose mean lag is
    ``(d - 1/2) dt`` (0 for the exact coupling, ``d = 0``)."""
    return (delay_steps - 0.5) * dt if delay_steps else 0.0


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


def coupled_system(experimental, computational, actuator, lag_s: float,
                   output: str = "floor"):
    """The linearised test as one python-control system (input: an extra reference force
    ``r_ext`` [N]; output: the force on floor i, or with ``output = "cell"`` the load cell
    the controller reads; the same for the two other actuators).

    ``experimental``, ``computational``: the two
    :class:`~sstt_mj.structure.building.LinearSubstructure` (``computational=None`` cuts the
    computational floors out: the force loop on the free floor alone, the reference only
    ``r_ext``); ``actuator``: :class:`IdealInterface`, :class:`ClosedForceLoop` or
    :class:`HydraulicForceLoop`; ``lag_s``: the reference's lag (:func:`effective_lag_s`).
    """
    from sstt_mj.experimental.hydraulic import linearized

    if output not in ("floor", "cell"):
        raise ValueError(f"output must be 'floor' or 'cell', got {output!r}")
    blocks = [_floors(experimental)]
    if isinstance(actuator, IdealInterface):
        blocks.append(ct.ss([], [], [], [[1.0]], inputs=["r"], outputs=["f"], name="act"))
        output = "floor"
    elif isinstance(actuator, HydraulicForceLoop):
        # the floor takes f_m (guides' friction included), the load cell in the rod reads
        # the rod force: the controller's measurement y
        floor, cell = (linearized(actuator.params, actuator.mass, output=o, floor_input=True)
                       for o in ("floor", "cell"))
        # third output: the stroke rate v_rel = v_mass - v_i (the fifth state less v_i)
        vrel_c, vrel_d = np.zeros((1, floor.nstates)), np.array([[0.0, -1.0]])
        vrel_c[0, 4] = 1.0
        lin = ct.ss(floor.A, floor.B, np.vstack([floor.C, cell.C, vrel_c]),
                    np.vstack([floor.D, cell.D, vrel_d]))
        blocks.append(_named(lin, ["u", "vi"], ["f", "y", "vrel"], "act"))
        blocks.append(_named(ct.tf2ss(actuator.controller), ["e"], ["uc"], "controller"))
        g, b = actuator.gain, actuator.friction_n_s_m   # b fed forward: tracks r - b v_rel
        blocks += [ct.summing_junction(inputs=["uc", "gv"], output="u", name="valve"),
                   ct.ss([], [], [], [[g]], inputs=["vi"], outputs=["gv"], name="g"),
                   ct.ss([], [], [], [[b]], inputs=["vrel"], outputs=["bv"], name="b"),
                   ct.summing_junction(inputs=["r", "-y", "-bv"], output="e", name="error")]
    elif isinstance(actuator, ClosedForceLoop):
        blocks.append(_named(ct.tf2ss(actuator.closed_loop), ["r"], ["f"], "act"))
        output = "floor"
    else:
        raise TypeError(f"unknown actuator model {actuator!r}")
    blocks.append(ct.summing_junction(inputs=["r_ext", "rd"], output="r", name="reference"))
    if computational is not None:
        blocks.append(_upper(computational))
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
