"""The force loop's physics samples of one structural step, compiled with numba.

:class:`CompiledSteps` runs what :meth:`sstt_mj.coupling.force_loop.ForceLoop.step` runs
(the controller, the actuator, the rig) for the ``substeps`` physics samples of one
structural step in one compiled call, with the same arithmetic in the same order, so that
the histories are those of the Python path to the bit (``tests/test_compiled.py``):

* the controller's state-space update (Eqn 3.2) and its command clamp, the floor-velocity
  compensation around it (:class:`controllers.interaction.FloorVelocityCompensation` on
  the MuJoCo rig's own velocities) or the ideal interface's pass-through;
* the actuator: Eqn 3.1 as a state space with its force clamp and command delay
  (:class:`~sstt_mj.experimental.actuator.IdentifiedActuator`), the ideal force source,
  or the servo-hydraulic model (:class:`~sstt_mj.experimental.hydraulic.
  HydraulicActuator`, its arithmetic ported line by line);
* on the MuJoCo rig (:class:`~sstt_mj.experimental.mujoco_rig.MuJoCoRig`): the ideal or
  servo table drive, ``mj_step2`` / ``mj_step1`` called from the compiled code (the C
  functions of MuJoCo's own shared library, through their addresses), the sensors with
  their seeded noise (the rig's own ``numpy.random.Generator``, the samples of a structural
  step drawn at once: the same numbers in the same order),
  the flexible mount's load cell, the end-stop bookkeeping, the piston's seal friction
  (``MuJoCoRig._seal_friction``: the piston's ``qfrc_constraint`` less its end stop's
  limit row, the ``jointlimitfrc`` sensor, both at fixed addresses), the yielding stories
  (``SampledStories.update``: :func:`bw_update_z` or :func:`bw_update_z_trapezoidal`,
  with Baber-Noori degradation, the hysteretic forces into ``qfrc_applied`` and the ideal
  table's drive); on the numerical twin the actuator samples (its floors' step in Python
  once per structural step);
* the records of the reference, command and load cell at the physics rate.

With the linear Newmark computational floors (the paper case, on the linear twin or the
MuJoCo rig) :meth:`CompiledSteps.run_steps` goes further: whole structural steps
(:func:`twin_steps`: the reference, the samples, the twin's Newmark step or the MuJoCo
rig's sensors read as :meth:`MuJoCoRig.sample` reads them, the computational Newmark step,
the record of the step in the histories, the every-step divergence and cylinder tests),
the coupling loop doing the checks of every 100 steps between two calls. The reference is
the last step's base shear, or what the compensator makes of it and of the achieved force
(``StructuralSteps.reference``): :class:`~controllers.compensators.
PolynomialExtrapolation` (:func:`_extrapolate`: ``weights @ buf`` by ``cblas_ddot``),
:class:`~controllers.compensators.ModelFeedforward` (that predictor, then its
``StateSpaceFilter.step`` by ``cblas_dgemv``) or :class:`~controllers.compensators.
AdaptiveCompensator` (:func:`_adaptive`: the recursive least squares line by line,
``np.dot(P, phi)`` by ``cblas_dgemv``, the dot products by ``cblas_ddot``, the clip, the
trace and the elementwise updates in numpy's order); their arrays are shared, their
scalar states (``_n``, ``r_prev``, ``peak``) copied in and back around each call.

The state-space products go through the very BLAS routines ``numpy.dot`` and ``@`` use
(``cblas_dgemv`` and ``cblas_ddot`` of NumPy's bundled OpenBLAS, by their addresses;
:func:`blas_reason` checks them against numpy at the start of each run), since a plain loop
sums in another order and differs in the last bits. No global state: no MuJoCo callback is
installed (``mjcb_control`` is one per process); each :class:`CompiledSteps` holds its
parts' addresses in its own arrays.

Yielding Newmark floors (:class:`~sstt_mj.structure.bouc_wen.HystereticNewmark`: the
computational floors, the twin's, the entire structure): their Newton step is
:func:`hysteretic_newmark_step` (:class:`CompiledNewmark`, which the integrator takes at its
construction, :func:`compiled_newmark`), its products and solves through numpy's own BLAS
``dgemv`` and LAPACK ``dgesv`` (:func:`lapack_reason` checks the latter against
``numpy.linalg.solve``); the structural step around it stays in Python, once per step.
``BoucWenStory.response`` (the hysteresis figures) is :func:`bw_response_z` (these Bouc-Wen
kernels are in :mod:`sstt_mj.structure.bouc_wen_compiled`, which imports nothing of sstt_mj).

What is not compiled runs in Python (:func:`compiled_steps` returns None and says why in
:func:`not_compiled_reason`): a controller given as a ``module:Class``, a controller, rig or
actuator of another type, a command check (the real-time target's); the whole structural
steps of :meth:`CompiledSteps.run_steps` also need linear Newmark computational floors and
no compensator or one of exactly those three types. The environment variable
``SSTT_PYTHON_LOOP=1`` forces the Python path everywhere (for debugging: the two paths give the same numbers;
``tests/test_compiled.py``, ``tests/test_compiled_yielding.py``).

State: while a run uses it, the parts' scalar states (the actuator's force and counts, the
hydraulic pressures, the rig's load cell, the end-stop contact) live in this object's
arrays; :meth:`CompiledSteps.sync` writes them back to the Python objects (the coupling
loop calls it before each check that reads them and when the run ends) and
:meth:`CompiledSteps.load` reads them in. The arrays views of the parts (filter states,
delay buffers, noise) are shared, not copied.
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from sstt_mj.structure.bouc_wen_compiled import (  # noqa: F401 (re-exported)
    BW_LEN,
    ENV_PYTHON_LOOP,
    CompiledNewmark,
    _dgemv,
    _gemv_of,
    _numpy_blas,
    gemv_reason,
    bw_energy_increment,
    bw_response_z,
    bw_update,
    bw_update_z,
    bw_update_z_trapezoidal,
    compiled_newmark,
    compiled_response,
    hysteretic_newmark_step,
    lapack_reason,
    python_forced,
    story_rows,
)

EVENT_CAPACITY = 64
"""Closed end-stop contacts held between two moves into the rig's list (at most
``substeps / 2 + 1`` close in one structural step)."""

# ---- layout of the arrays the kernel reads (A: addresses, P: parameters, X: float state,
#      I: integer configuration and state) ----------------------------------------------------
(A_STEP1, A_STEP2, A_M, A_D, A_DGEMV, A_QPOS, A_QVEL, A_CTRL, A_SD, A_PASSIVE, A_BIAS,
 A_CONSTRAINT, A_CM, A_CXU, A_COUT, A_AM, A_AXU, A_AOUT, A_DBUF, A_NOISE, A_Z, A_SIGMA,
 A_RNZ_K, A_RNZ_R, A_AG, A_REF, A_CMD, A_FORCE, A_EVENTS, A_ZBUF, A_P, A_X, A_I,
 A_DDOT, A_TA, A_TB, A_TZ, A_TIN, A_CA, A_CB, A_CZ, A_CIN, A_SHEAR_ROW, A_TMP1, A_TMP2,
 A_HU, A_HV, A_HA, A_HTABLE, A_HSEP, A_HCBA, A_HSHEAR, A_HREF, A_HACH, A_HSTROKE, A_HCMD,
 A_SUMB, A_SU, A_SV, A_SA, A_SACC, A_APPLIED, A_BW, A_BZ, A_BX, A_BE, A_BPEAK, A_BFH,
 A_BYQ, A_BYV, A_KW, A_KBUF, A_KM, A_KXU, A_KOUT, A_KTHETA, A_KPM, A_KR, A_KF, A_KPHI,
 A_KPPHI, A_KK, A_KOUTER, A_KLO, A_KHI, A_N) = range(86)

(P_CLIM, P_FGAIN, P_FLIM, P_FFRIC, P_CAP, P_RPISTON, P_RTABLE, P_KP, P_KD, P_H, P_STROKE,
 P_HA, P_HL, P_HVD, P_HBETA, P_HHS, P_F11, P_F12, P_F21, P_F22, P_G1, P_G2, P_HLIM, P_HD,
 P_HCL, P_HPS, P_HPR, P_HKQ, P_HDP0, P_HLAM, P_HRLAM, P_HFC, P_HVC, P_HB, P_DT,
 P_TDT, P_TCMS, P_TLIMSQ, P_TLBOUND, P_KGAIN, P_KC1, P_KC2, P_KFORGET, P_KCAP,
 P_N) = range(45)

(X_FORCE, X_LVDT, X_SLAB, X_TIME, X_XG, X_VG, X_AFORCE, X_HP1, X_HP2, X_HX, X_HXD, X_HPF,
 X_HROD, X_HPEAKOUT, X_HPEAKP, X_HLOWP, X_OPEN_T, X_OPEN_SIDE, X_OPEN_V, X_OPEN_PEAK,
 X_STROKE, X_RATE, X_TTABLE, X_TMRA, X_SEAL, X_KRPREV, X_KPEAK, X_N) = range(28)

(I_RIG, I_CTRL, I_HAS_CLIM, I_HAS_FLIM, I_CSAT, I_FSAT, I_CN, I_ACT, I_HAS_CAP, I_AN,
 I_DSAMPLES, I_DK, I_ACLAMPED, I_HSAT, I_HOUT, I_HSUB, I_TABLE, I_NRNZ, I_QP, I_VP, I_VT,
 I_V0, I_NFLOORS, I_UFORCE, I_UTABLE, I_SLOAD, I_STABLE, I_NOISY, I_NSENS, I_CELL, I_VM,
 I_STOPS, I_OPEN, I_EVC, I_SUBSTEPS, I_TNI, I_TNC, I_Q0, I_STACC, I_SPISTON, I_LEFT,
 I_FRICTION, I_SLIMIT, I_NSTORIES, I_APPLIED, I_KIND, I_KORDER, I_KN, I_KFN, I_KADAPT,
 I_N) = range(51)


RIG_MUJOCO, RIG_TWIN = 0, 1
CTRL_PASS, CTRL_FILTER, CTRL_FLOOR = 0, 1, 2
ACT_TF, ACT_IDEAL, ACT_HYD = 0, 1, 2
TABLE_IDEAL, TABLE_SERVO = 0, 1
CELL_INLINE, CELL_ROD, CELL_MOUNT = 0, 1, 2
COMP_NONE, COMP_POLY, COMP_FEEDFORWARD, COMP_ADAPTIVE = 0, 1, 2, 3


def _python_forced() -> bool:
    return python_forced()


# ---- addresses of the C functions -------------------------------------------------------------
def _c_functions() -> tuple[int, int, int, int]:
    """Addresses of MuJoCo's ``mj_step1``, ``mj_step2`` and NumPy's ``cblas_dgemv`` and
    ``cblas_ddot``."""
    import mujoco

    lib = ctypes.CDLL(str(next(Path(mujoco.__file__).parent.glob("libmujoco.so*"))))
    step1 = ctypes.cast(lib.mj_step1, ctypes.c_void_p).value
    step2 = ctypes.cast(lib.mj_step2, ctypes.c_void_p).value
    return (step1, step2, _numpy_blas("scipy_cblas_dgemv64_"),
            _numpy_blas("scipy_cblas_ddot64_"))


# ---- C calls from compiled code -------------------------------------------------------------
@intrinsic
def _call_md(typingctx, fn, m, d):
    """``fn(m, d)``: the C function ``void (const mjModel*, mjData*)`` at address ``fn``."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(ir.VoidType(), [i64, i64])
        builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [args[1], args[2]])
        return context.get_dummy_value()
    return sig, codegen


@intrinsic
def _f64(typingctx, addr):
    """The address ``addr`` as a ``double*``."""
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(signature.return_type))
    return sig, codegen


@intrinsic
def _i64(typingctx, addr):
    """The address ``addr`` as an ``int64*``."""
    sig = types.CPointer(types.int64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(signature.return_type))
    return sig, codegen


def blas_reason() -> str | None:
    """None when the C functions are found and the BLAS routines give ``numpy.dot``'s
    products to the bit (:func:`~sstt_mj.structure.bouc_wen_compiled.gemv_reason` for the
    matrix-vector product, then the dot product on random vectors of the loop's sizes),
    else why not."""
    why = gemv_reason()
    if why:
        return why
    try:
        dot = _c_functions()[3]
    except (OSError, StopIteration, AttributeError) as exc:
        return f"the C functions were not found ({exc})"
    rng = np.random.default_rng(16)
    for rows in range(2, 12):
        x, y = rng.standard_normal(rows), rng.standard_normal(rows)
        if _dot_of(dot, x, y) != float(x @ y) or _dot_of(dot, x, x) != x.dot(x):
            return "numpy's dot product does not use the BLAS routine found"
    return None


@numba.njit(cache=True)
def _dot_of(fn, x, y):
    """``x . y`` by the ``cblas_ddot`` at address ``fn`` (:func:`blas_reason`)."""
    return _ddot(fn, x.shape[0], x.ctypes.data, y.ctypes.data)


_BIG = 1 << 40   # the shape of a view whose length the kernel does not need (no bounds checks)


@numba.njit(cache=True)
def _floor_velocity(qvel, vt, v0, n):
    """``qvel[vt] + qvel[v0:v0 + n].sum()`` summed as NumPy sums fewer than 8 elements
    (left to right; from 8 on it sums pairwise, which the compiled path does not cover)."""
    total = qvel[v0]
    for i in range(1, n):
        total += qvel[v0 + i]
    return qvel[vt] + total


@numba.njit(cache=True)
def _hydraulic_step(P, X, I, dbuf, command, stroke, stroke_rate):
    """:meth:`HydraulicActuator.step`, the same operations in the same order."""
    nd = I[I_DSAMPLES]
    if nd:
        kk = I[I_DK]
        u = dbuf[kk]
        dbuf[kk] = command
        I[I_DK] = (kk + 1) % nd
    else:
        u = command
    v = stroke_rate
    s = stroke
    A = P[P_HA]
    L = P[P_HL]
    if s > L:
        if s > X[X_HPEAKOUT]:
            X[X_HPEAKOUT] = s
        s = L
        I[I_HOUT] += 1
    elif s < -L:
        if -s > X[X_HPEAKOUT]:
            X[X_HPEAKOUT] = -s
        s = -L
        I[I_HOUT] += 1
    Vd, beta, hs = P[P_HVD], P[P_HBETA], P[P_HHS]
    c1 = beta * hs / (Vd + A * (L + s))
    c2 = beta * hs / (Vd + A * (L - s))
    f11, f12, f21, f22, g1, g2 = P[P_F11], P[P_F12], P[P_F21], P[P_F22], P[P_G1], P[P_G2]
    lim, d, cl = P[P_HLIM], P[P_HD], P[P_HCL]
    ps, pr = P[P_HPS], P[P_HPR]
    kq, dp0, lam = P[P_HKQ], P[P_HDP0], P[P_HLAM]
    rlam = P[P_HRLAM]
    av = A * v
    x, xd, p1, p2 = X[X_HX], X[X_HXD], X[X_HP1], X[X_HP2]
    clamped = False
    saturated = False
    for _ in range(I[I_HSUB]):
        xn = f11 * x + f12 * xd + g1 * u
        xd = f21 * x + f22 * xd + g2 * u
        x = xn
        if x > lim:
            x, xd, saturated = lim, 0.0, True
        elif x < -lim:
            x, xd, saturated = -lim, 0.0, True
        if x > d:
            xe = x - d
        elif x < -d:
            xe = x + d
        else:
            xe = 0.0
        k = kq * xe
        if xe >= 0.0:
            dp1, dp2 = ps - p1, p2 - pr
        else:
            dp1, dp2 = p1 - pr, ps - p2
        a1, a2 = abs(dp1), abs(dp2)
        if a1 > lam:
            r1 = math.sqrt(a1 / dp0)
            s1 = 0.5 * r1 / a1
        else:
            r1 = a1 * rlam
            s1 = rlam
        if a2 > lam:
            r2 = math.sqrt(a2 / dp0)
            s2 = 0.5 * r2 / a2
        else:
            r2 = a2 * rlam
            s2 = rlam
        if dp1 < 0.0:
            r1 = -r1
        if dp2 < 0.0:
            r2 = -r2
        q1 = k * r1
        q2 = -k * r2
        ak = abs(k)
        g1s, g2s = ak * s1, ak * s2
        leak = cl * (p1 - p2)
        n1 = p1 + c1 * (q1 - av - leak) / (1.0 + c1 * (g1s + cl))
        n2 = p2 + c2 * (q2 + av + leak) / (1.0 + c2 * (g2s + cl))
        if n1 < 0.0:
            n1, clamped = 0.0, True
        elif n1 > ps:
            n1, clamped = ps, True
        if n2 < 0.0:
            n2, clamped = 0.0, True
        elif n2 > ps:
            n2, clamped = ps, True
        p1, p2 = n1, n2
    X[X_HX], X[X_HXD], X[X_HP1], X[X_HP2] = x, xd, p1, p2
    if p1 > X[X_HPEAKP]:
        X[X_HPEAKP] = p1
    if p2 > X[X_HPEAKP]:
        X[X_HPEAKP] = p2
    if p1 < X[X_HLOWP]:
        X[X_HLOWP] = p1
    if p2 < X[X_HLOWP]:
        X[X_HLOWP] = p2
    if clamped:
        I[I_ACLAMPED] += 1
    if saturated:
        I[I_HSAT] += 1
    fp = A * (p1 - p2)
    rod = -fp
    if P[P_HFC]:
        rod += P[P_HFC] * math.tanh(v / P[P_HVC])
    X[X_HPF] = -fp
    X[X_HROD] = rod
    force = rod + P[P_HB] * v
    X[X_AFORCE] = force
    return force


@numba.njit(cache=True)
def _stories_step(A, ns, qpos, applied):
    """``SampledStories.update`` on the stories' drifts in ``qpos``, the hysteretic forces
    into ``qfrc_applied`` as ``MuJoCoRig.step`` puts them (``-forces``)."""
    bw = numba.carray(_f64(A[A_BW]), (ns, BW_LEN))
    z = numba.carray(_f64(A[A_BZ]), ns)
    x = numba.carray(_f64(A[A_BX]), ns)
    e = numba.carray(_f64(A[A_BE]), ns)
    peak = numba.carray(_f64(A[A_BPEAK]), ns)
    fh = numba.carray(_f64(A[A_BFH]), ns)
    yq = numba.carray(_i64(A[A_BYQ]), ns)
    yv = numba.carray(_i64(A[A_BYV]), ns)
    for m in range(ns):
        x1 = qpos[yq[m]]
        dx = x1 - x[m]
        if dx == 0.0:
            continue
        z0 = z[m]
        b = bw[m]
        z[m] = bw_update(b, z0, dx, e[m])[0]
        e[m] += bw_energy_increment(b, z0, z[m], dx)
        x[m] = x1
        if abs(x1) > peak[m]:
            peak[m] = abs(x1)
    for m in range(ns):
        applied[yv[m]] = -(fh[m] * z[m])


@numba.njit(cache=True)
def structural_step(A, reference, at, substeps):
    """The ``substeps`` physics samples ``at -> at + substeps`` of the force loop (module
    docstring) under ``reference`` [N]; returns the last valve command [V]. ``A`` holds
    the addresses of everything else (one array argument: each costs its unboxing)."""
    P = numba.carray(_f64(A[A_P]), P_N)
    X = numba.carray(_f64(A[A_X]), X_N)
    I = numba.carray(_i64(A[A_I]), I_N)
    return _samples(A, P, X, I, reference, at, substeps)


@numba.njit(cache=True)
def _samples(A, P, X, I, reference, at, substeps):
    """:func:`structural_step` with the parameter and state arrays at hand."""
    on_mujoco = I[I_RIG] == RIG_MUJOCO
    ctrl_kind, cn = I[I_CTRL], I[I_CN]
    act_kind, an = I[I_ACT], I[I_AN]
    gemv = A[A_DGEMV]
    ag = numba.carray(_f64(A[A_AG]), _BIG)
    ref_rec = numba.carray(_f64(A[A_REF]), _BIG)
    cmd_rec = numba.carray(_f64(A[A_CMD]), _BIG)
    force_rec = numba.carray(_f64(A[A_FORCE]), _BIG)
    cxu = numba.carray(_f64(A[A_CXU]), _BIG)
    cout = numba.carray(_f64(A[A_COUT]), _BIG)
    axu = numba.carray(_f64(A[A_AXU]), _BIG)
    aout = numba.carray(_f64(A[A_AOUT]), _BIG)
    dbuf = numba.carray(_f64(A[A_DBUF]), _BIG)
    qpos = numba.carray(_f64(A[A_QPOS]), _BIG)
    qvel = numba.carray(_f64(A[A_QVEL]), _BIG)
    ctrl = numba.carray(_f64(A[A_CTRL]), _BIG)
    sd = numba.carray(_f64(A[A_SD]), _BIG)
    passive = numba.carray(_f64(A[A_PASSIVE]), _BIG)
    bias = numba.carray(_f64(A[A_BIAS]), _BIG)
    constraint = numba.carray(_f64(A[A_CONSTRAINT]), _BIG)
    applied = numba.carray(_f64(A[A_APPLIED]), _BIG)
    noise = numba.carray(_f64(A[A_NOISE]), _BIG)
    z = numba.carray(_f64(A[A_Z]), _BIG)
    sigma = numba.carray(_f64(A[A_SIGMA]), _BIG)
    rnz_k = numba.carray(_i64(A[A_RNZ_K]), _BIG)
    rnz_r = numba.carray(_f64(A[A_RNZ_R]), _BIG)
    events = numba.carray(_f64(A[A_EVENTS]), _BIG)
    zbuf = numba.carray(_f64(A[A_ZBUF]), _BIG)
    qp, vp, vt = I[I_QP], I[I_VP], I[I_VT]
    nf = I[I_NFLOORS]
    u = 0.0
    for j in range(substeps):
        k = at + j + 1
        a_next = ag[k]
        y = X[X_FORCE]
        # the controller (ForceController.step, FloorVelocityCompensation.step)
        if ctrl_kind == CTRL_PASS:
            u = reference
        else:
            r = reference
            if ctrl_kind == CTRL_FLOOR and P[P_FFRIC] != 0.0:
                r = r - P[P_FFRIC] * qvel[vp]
            cxu[cn] = r - y
            _dgemv(gemv, cn + 2, cn + 1, A[A_CM], A[A_CXU], A[A_COUT])
            for i in range(cn):
                cxu[i] = cout[i]
            u = cout[cn]
            if I[I_HAS_CLIM]:
                lim = P[P_CLIM]
                if u > lim or u < -lim:
                    I[I_CSAT] += 1
                    u = lim if u > 0 else -lim
            if ctrl_kind == CTRL_FLOOR:
                u = u + P[P_FGAIN] * _floor_velocity(qvel, vt, I[I_V0], nf)
                if I[I_HAS_FLIM]:
                    lim = P[P_FLIM]
                    if u > lim or u < -lim:
                        I[I_FSAT] += 1
                        u = lim if u > 0 else -lim
        # the actuator, with the piston's motion of the sample's start
        if on_mujoco:
            stroke, rate = qpos[qp], qvel[vp]
        else:
            stroke, rate = X[X_STROKE], X[X_RATE]
        if act_kind == ACT_HYD:
            f = _hydraulic_step(P, X, I, dbuf, u, stroke, rate)
        else:
            ds = I[I_DSAMPLES]
            if ds == 0:
                c = u
            else:
                dk = I[I_DK]
                c = dbuf[dk]
                dbuf[dk] = u
                I[I_DK] = (dk + 1) % ds
            if act_kind == ACT_TF:
                axu[an] = c
                _dgemv(gemv, an + 2, an + 1, A[A_AM], A[A_AXU], A[A_AOUT])
                for i in range(an):
                    axu[i] = aout[i]
                raw = aout[an + 1]
            else:
                raw = c
            f = raw
            if I[I_HAS_CAP]:   # min(max(raw, -cap), cap), Python's tie and NaN rules
                cap = P[P_CAP]
                if -cap > f:
                    f = -cap
                if cap < f:
                    f = cap
            X[X_AFORCE] = f
            if f != raw:
                I[I_ACLAMPED] += 1
        if not on_mujoco:   # the twin: its load cell is the actuator's force
            X[X_FORCE] = f
            ref_rec[k] = reference
            cmd_rec[k] = u
            force_rec[k] = f
            continue
        # MuJoCoRig.step: the yielding stories, the motor, the table drive, MuJoCo's sample
        if I[I_NSTORIES]:
            _stories_step(A, I[I_NSTORIES], qpos, applied)
        ctrl[I[I_UFORCE]] = -f
        if I[I_TABLE] == TABLE_IDEAL:
            free = -P[P_RPISTON] * f
            for i in range(I[I_NRNZ]):
                kk = rnz_k[i]
                free += rnz_r[i] * (passive[kk] - bias[kk])
            if I[I_APPLIED]:
                for i in range(I[I_NRNZ]):
                    free += rnz_r[i] * applied[rnz_k[i]]
            ft = (a_next - free) / P[P_RTABLE]
        else:
            h = P[P_H]
            X[X_VG] += h * a_next
            X[X_XG] += h * X[X_VG]
            ft = P[P_KP] * (X[X_XG] - X[X_LVDT]) - P[P_KD] * qvel[vt]
        ctrl[I[I_UTABLE]] = ft
        if I[I_VM] >= 0:
            X[X_SLAB] = -passive[I[I_VM]]
        _call_md(A[A_STEP2], A[A_M], A[A_D])
        if I[I_FRICTION]:   # MuJoCoRig._seal_friction: qfrc_constraint less the stop's row
            seal = constraint[vp]
            if I[I_STOPS]:
                if stroke > P[P_STROKE]:
                    seal = seal + sd[I[I_SLIMIT]]
                elif stroke < -P[P_STROKE]:
                    seal = seal - sd[I[I_SLIMIT]]
            X[X_SEAL] = seal
        _call_md(A[A_STEP1], A[A_M], A[A_D])
        X[X_TIME] += P[P_DT]
        # the sensors (MuJoCoRig._measure)
        if I[I_NOISY]:
            ns = I[I_NSENS]
            for i in range(ns):
                z[i] = zbuf[j * ns + i]
            for i in range(ns):
                noise[i] = z[i] * sigma[i]
        cell = I[I_CELL]
        if cell == CELL_MOUNT:
            F = X[X_SLAB] + noise[nf + 1]
        elif cell == CELL_ROD:
            F = X[X_HROD] + noise[nf + 1]
        else:
            F = -sd[I[I_SLOAD]] - X[X_SEAL] + noise[nf + 1]
        X[X_FORCE] = F
        X[X_LVDT] = sd[I[I_STABLE]] + noise[nf + 3]
        # the end stops (MuJoCoRig._track_stop)
        if I[I_STOPS]:
            s = qpos[qp]
            L = P[P_STROKE]
            outside = s > L or s < -L
            if outside or I[I_OPEN]:
                fs = abs(constraint[vp])
                if not I[I_OPEN]:
                    I[I_OPEN] = 1
                    X[X_OPEN_T] = X[X_TIME]
                    X[X_OPEN_SIDE] = 1.0 if s > 0 else -1.0
                    X[X_OPEN_V] = qvel[vp]
                    X[X_OPEN_PEAK] = fs
                else:
                    if fs > X[X_OPEN_PEAK]:
                        X[X_OPEN_PEAK] = fs
                    if not outside:
                        e = I[I_EVC]
                        events[4 * e] = X[X_OPEN_T]
                        events[4 * e + 1] = X[X_OPEN_SIDE]
                        events[4 * e + 2] = X[X_OPEN_V]
                        events[4 * e + 3] = X[X_OPEN_PEAK]
                        I[I_EVC] = e + 1
                        I[I_OPEN] = 0
        ref_rec[k] = reference
        cmd_rec[k] = u
        force_rec[k] = F
    return u


@intrinsic
def _ddot(typingctx, fn, n, x, y):
    """``x . y`` (``n`` doubles at addresses ``x`` and ``y``) by the ``cblas_ddot`` (64-bit
    integers) at address ``fn``, as ``numpy`` takes a vector's dot product."""
    sig = types.float64(types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64, f64 = ir.IntType(64), ir.DoubleType()
        p = f64.as_pointer()
        fnty = ir.FunctionType(f64, [i64, p, i64, p, i64])
        inc = ir.Constant(i64, 1)
        return builder.call(builder.inttoptr(args[0], fnty.as_pointer()),
                            [args[1], builder.inttoptr(args[2], p), inc,
                             builder.inttoptr(args[3], p), inc])
    return sig, codegen


@numba.njit(cache=True)
def _newmark_step(gemv, A_, B_, z_, in_, t1_, t2_, rows, inputs):
    """``Newmark.step``: ``z = A z + B inputs`` (two products, then their sum), in place."""
    _dgemv(gemv, rows, rows, A_, z_, t1_)
    _dgemv(gemv, rows, inputs, B_, in_, t2_)
    z = numba.carray(_f64(z_), rows)
    t1 = numba.carray(_f64(t1_), rows)
    t2 = numba.carray(_f64(t2_), rows)
    for i in range(rows):
        z[i] = t1[i] + t2[i]


@numba.njit(cache=True)
def _extrapolate(A, P, I, base_shear):
    """``PolynomialExtrapolation.step``: the base shear into the buffer, the start-up's
    held sample or ``weights @ buf`` (numpy's ``cblas_ddot``)."""
    order = I[I_KORDER]
    buf = numba.carray(_f64(A[A_KBUF]), order + 1)
    for i in range(order, 0, -1):
        buf[i] = buf[i - 1]
    buf[0] = base_shear
    if I[I_KN] < order:
        I[I_KN] += 1
        return P[P_KGAIN] * base_shear
    return _ddot(A[A_DDOT], order + 1, A[A_KW], A[A_KBUF])


@numba.njit(cache=True)
def _adaptive(A, P, X, I, base_shear, achieved):
    """``AdaptiveCompensator.step`` line by line (its products by numpy's ``cblas_dgemv``
    and ``cblas_ddot``, its elementwise operations in numpy's order)."""
    gemv, dot = A[A_DGEMV], A[A_DDOT]
    R = numba.carray(_f64(A[A_KR]), 3)
    f = numba.carray(_f64(A[A_KF]), 4)
    theta = numba.carray(_f64(A[A_KTHETA]), 3)
    Pm = numba.carray(_f64(A[A_KPM]), 9)
    phi = numba.carray(_f64(A[A_KPHI]), 3)
    Pphi = numba.carray(_f64(A[A_KPPHI]), 3)
    K = numba.carray(_f64(A[A_KK]), 3)
    outer = numba.carray(_f64(A[A_KOUTER]), 9)
    lo = numba.carray(_f64(A[A_KLO]), 3)
    hi = numba.carray(_f64(A[A_KHI]), 3)
    c1, c2 = P[P_KC1], P[P_KC2]
    R[2] = R[1]
    R[1] = R[0]
    R[0] = base_shear
    f[3] = f[2]
    f[2] = f[1]
    f[1] = f[0]
    f[0] = achieved
    I[I_KN] += 1
    a = abs(achieved)
    if a > X[X_KPEAK]:          # Python's max(peak, abs(f))
        X[X_KPEAK] = a
    peak = X[X_KPEAK]
    if I[I_KADAPT] and I[I_KN] > 4 and peak > 0:
        inv = 1.0 / peak
        phi[0] = f[1] * inv
        phi[1] = c1 * (f[1] - f[2]) * inv
        phi[2] = c2 * (f[1] - 2 * f[2] + f[3]) * inv
        _dgemv(gemv, 3, 3, A[A_KPM], A[A_KPHI], A[A_KPPHI])
        denom = 1.0 + _ddot(dot, 3, A[A_KPHI], A[A_KPPHI])
        err = X[X_KRPREV] * inv - _ddot(dot, 3, A[A_KPHI], A[A_KTHETA])
        s = 1.0 / denom
        for i in range(3):
            K[i] = Pphi[i] * s
        for i in range(3):
            theta[i] = theta[i] + K[i] * err
        for i in range(3):      # np.clip with array bounds (NaN kept)
            t = theta[i]
            if t < lo[i]:
                theta[i] = lo[i]
            elif t > hi[i]:
                theta[i] = hi[i]
        for i in range(3):
            for j in range(3):
                outer[3 * i + j] = K[i] * Pphi[j]
        for i in range(9):
            Pm[i] = Pm[i] - outer[i]
        if (Pm[0] + Pm[4]) + Pm[8] < P[P_KCAP]:   # np.trace: the diagonal in order
            for i in range(9):
                Pm[i] = Pm[i] / P[P_KFORGET]
    if I[I_KN] < 3:
        r = theta[0] * base_shear
    else:
        phi[0] = R[0] * 1.0
        phi[1] = c1 * (R[0] - R[1]) * 1.0
        phi[2] = c2 * (R[0] - 2 * R[1] + R[2]) * 1.0
        r = _ddot(dot, 3, A[A_KTHETA], A[A_KPHI])
    X[X_KRPREV] = r
    return r


@numba.njit(cache=True)
def _compensate(A, P, X, I, base_shear, achieved):
    """``compensator.step(base_shear, achieved_force)`` of the kind in ``I[I_KIND]``."""
    kind = I[I_KIND]
    if kind == COMP_ADAPTIVE:
        return _adaptive(A, P, X, I, base_shear, achieved)
    u = _extrapolate(A, P, I, base_shear)
    if kind == COMP_POLY:
        return u
    # ModelFeedforward: its StateSpaceFilter.step on the prediction
    fn = I[I_KFN]
    kxu = numba.carray(_f64(A[A_KXU]), fn + 1)
    kout = numba.carray(_f64(A[A_KOUT]), fn + 2)
    kxu[fn] = u
    _dgemv(A[A_DGEMV], fn + 2, fn + 1, A[A_KM], A[A_KXU], A[A_KOUT])
    for i in range(fn):
        kxu[i] = kout[i]
    return kout[fn]


@numba.njit(cache=True)
def twin_steps(A, n0, n1, substeps):
    """Structural steps ``n0 .. n1 - 1`` of the coupling loop (the numerical twin or the
    MuJoCo rig, the linear Newmark computational floors): the reference (last step's
    base shear, through the compensator if any: :func:`_compensate`), the physics samples, the twin's step or the rig's sensors,
    the computational step, the record of the step and the tests of every step
    (``StructuralSteps.finish``). Returns ``n1``, or ``-m`` when a test of step ``m``
    failed (the caller looks at that step, as ``finish`` does)."""
    P = numba.carray(_f64(A[A_P]), P_N)
    X = numba.carray(_f64(A[A_X]), X_N)
    I = numba.carray(_i64(A[A_I]), I_N)
    gemv, dot = A[A_DGEMV], A[A_DDOT]
    ag = numba.carray(_f64(A[A_AG]), _BIG)
    tz = numba.carray(_f64(A[A_TZ]), _BIG)
    tin = numba.carray(_f64(A[A_TIN]), 2)
    cz = numba.carray(_f64(A[A_CZ]), _BIG)
    cin = numba.carray(_f64(A[A_CIN]), 1)
    hu = numba.carray(_f64(A[A_HU]), _BIG)
    hv = numba.carray(_f64(A[A_HV]), _BIG)
    ha = numba.carray(_f64(A[A_HA]), _BIG)
    htable = numba.carray(_f64(A[A_HTABLE]), _BIG)
    hsep = numba.carray(_f64(A[A_HSEP]), _BIG)
    hcba = numba.carray(_f64(A[A_HCBA]), _BIG)
    hshear = numba.carray(_f64(A[A_HSHEAR]), _BIG)
    href = numba.carray(_f64(A[A_HREF]), _BIG)
    hach = numba.carray(_f64(A[A_HACH]), _BIG)
    hstroke = numba.carray(_f64(A[A_HSTROKE]), _BIG)
    hcmd = numba.carray(_f64(A[A_HCMD]), _BIG)
    ni, nc = I[I_TNI], I[I_TNC]
    nfl = ni + nc
    h, cms, limsq = P[P_TDT], P[P_TCMS], P[P_TLIMSQ]
    on_mujoco = I[I_RIG] == RIG_MUJOCO
    sd = numba.carray(_f64(A[A_SD]), _BIG)
    noise = numba.carray(_f64(A[A_NOISE]), _BIG)
    su = numba.carray(_f64(A[A_SU]), _BIG)
    sv = numba.carray(_f64(A[A_SV]), _BIG)
    sa = numba.carray(_f64(A[A_SA]), _BIG)
    sacc = numba.carray(_i64(A[A_SACC]), _BIG)
    zbuf0 = A[A_ZBUF]
    step_noise = 8 * substeps * I[I_NSENS]
    compensated = I[I_KIND] != COMP_NONE
    for n in range(n0, n1):
        r = hshear[n]
        if compensated:   # StructuralSteps.reference
            r = _compensate(A, P, X, I, r, hach[n])
        A[A_ZBUF] = zbuf0 + (n - n0) * step_noise
        u = _samples(A, P, X, I, r, n * substeps, substeps)
        force = X[X_AFORCE]
        a_t = ag[(n + 1) * substeps]
        m = n + 1
        row = m * nfl
        if on_mujoco:   # MuJoCoRig.sample, then the computational step and the record
            _dgemv(gemv, ni, ni, A[A_SUMB], A[A_QPOS] + 8 * I[I_Q0], A[A_SU])
            _dgemv(gemv, ni, ni, A[A_SUMB], A[A_QVEL] + 8 * I[I_V0], A[A_SV])
            for i in range(ni):
                sa[i] = sd[sacc[i]]
            table = sd[I[I_STACC]]
            true_sep = sa[ni - 1]
            if I[I_NOISY]:
                for i in range(ni):
                    sa[i] += noise[1 + i]
                table += noise[0]
            stroke_meas = sd[I[I_SPISTON]] + noise[ni + 2]
            a_drive = sa[ni - 1]
            cin[0] = a_drive
            _newmark_step(gemv, A[A_CA], A[A_CB], A[A_CZ], A[A_CIN], A[A_TMP1], A[A_TMP2],
                          3 * nc, 1)
            shear = _ddot(dot, 3 * nc, A[A_SHEAR_ROW], A[A_CZ])
            for i in range(ni):
                hu[row + i] = su[i]
                hv[row + i] = sv[i]
                ha[row + i] = sa[i]
            for i in range(nc):
                hu[row + ni + i] = su[ni - 1] + cz[i]
                hv[row + ni + i] = sv[ni - 1] + cz[nc + i]
                ha[row + ni + i] = a_drive + cz[2 * nc + i]
            htable[m] = table
            hsep[m] = true_sep
            hcba[m] = a_drive
            hshear[m] = shear
            href[m] = r
            hach[m] = X[X_FORCE]
            hstroke[m] = stroke_meas
            hcmd[m] = u
            sq = _ddot(dot, nfl, A[A_HU] + 8 * row, A[A_HU] + 8 * row)
            if I[I_LEFT] and X[X_HPEAKOUT] > P[P_TLBOUND]:
                A[A_ZBUF] = zbuf0
                return -m
            if not (sq <= limsq and math.isfinite(shear) and math.isfinite(X[X_FORCE])):
                A[A_ZBUF] = zbuf0
                return -m
            continue
        # NumericalTwin._structural_step
        X[X_TTABLE] = a_t
        tin[0] = a_t
        tin[1] = force
        _newmark_step(gemv, A[A_TA], A[A_TB], A[A_TZ], A[A_TIN], A[A_TMP1], A[A_TMP2],
                      3 * ni, 2)
        acc = -force / cms - (a_t + tz[3 * ni - 1])
        acc_sum = X[X_TMRA] + acc
        X[X_STROKE] += h * X[X_RATE] + h * h / 4 * acc_sum
        X[X_RATE] += h / 2 * acc_sum
        X[X_TMRA] = acc
        # its sample; ComputationalSubstructure.step on the separation acceleration
        a_drive = tz[3 * ni - 1] + a_t
        cin[0] = a_drive
        _newmark_step(gemv, A[A_CA], A[A_CB], A[A_CZ], A[A_CIN], A[A_TMP1], A[A_TMP2],
                      3 * nc, 1)
        shear = _ddot(dot, 3 * nc, A[A_SHEAR_ROW], A[A_CZ])
        # StructuralSteps._record of t_{n+1}
        for i in range(ni):
            hu[row + i] = tz[i]
            hv[row + i] = tz[ni + i]
            ha[row + i] = tz[2 * ni + i] + a_t
        for i in range(nc):
            hu[row + ni + i] = tz[ni - 1] + cz[i]
            hv[row + ni + i] = tz[2 * ni - 1] + cz[nc + i]
            ha[row + ni + i] = a_drive + cz[2 * nc + i]
        htable[m] = a_t
        hsep[m] = a_drive
        hcba[m] = a_drive
        hshear[m] = shear
        href[m] = r
        hach[m] = force
        hstroke[m] = X[X_STROKE]
        hcmd[m] = u
        # the divergence test of every step (StructuralSteps.finish)
        sq = _ddot(dot, nfl, A[A_HU] + 8 * row, A[A_HU] + 8 * row)
        if not (sq <= limsq and math.isfinite(shear) and math.isfinite(force)):
            return -m
    A[A_ZBUF] = zbuf0
    return n1


# ---- building ---------------------------------------------------------------------------------
def _compensator_kind(k) -> int | None:
    """The kind :func:`twin_steps` runs for compensator ``k`` (its exact type, arrays of
    the expected layout), or None (it then runs in Python)."""
    from controllers.compensators import (AdaptiveCompensator, ModelFeedforward,
                                          PolynomialExtrapolation)

    def ok(*arrays):
        return all(a.flags.c_contiguous and a.dtype == np.float64 for a in arrays)
    if type(k) is PolynomialExtrapolation:
        return COMP_POLY if ok(k.weights, k.buf) else None
    if type(k) is ModelFeedforward:
        p, f = k.predictor, k.filter
        if type(p) is PolynomialExtrapolation and ok(p.weights, p.buf, f._M, f._xu, f._out):
            return COMP_FEEDFORWARD
        return None
    if type(k) is AdaptiveCompensator:
        arrays = (k.theta, k.P, k.R, k.f, k.phi, k.Pphi, k._k, k._outer, k.lo, k.hi)
        if ok(*arrays) and k.P.shape == (3, 3) and len(k.R) == 3 and len(k.f) == 4:
            return COMP_ADAPTIVE
    return None


def not_compiled_reason(rig, controller, check=None) -> str | None:
    """Why the force loop of ``rig`` and ``controller`` runs in Python, or None when the
    compiled path covers it."""
    from controllers.controller_file import ForceController, PassThrough
    from controllers.interaction import FloorVelocityCompensation
    from sstt_mj.experimental.actuator import IdealActuator, IdentifiedActuator
    from sstt_mj.experimental.hydraulic import HydraulicActuator
    from sstt_mj.experimental.mujoco_rig import MuJoCoRig
    from sstt_mj.experimental.twin import NumericalTwin

    if _python_forced():
        return f"{ENV_PYTHON_LOOP} is set"
    if check is not None:
        return "a command check runs in Python"
    why = blas_reason()
    if why:
        return why
    if type(rig) is not MuJoCoRig:
        if type(rig) is not NumericalTwin:
            return f"rig {type(rig).__name__}"
        if rig.substeps < 1:
            return "no substeps"
    act = rig.actuator
    if type(act) not in (IdentifiedActuator, IdealActuator, HydraulicActuator):
        return f"actuator {type(act).__name__}"
    if type(act) is IdentifiedActuator and act.filt._n < 1:
        return "a static actuator model"
    inner = controller
    if type(controller) is FloorVelocityCompensation:
        if type(rig) is not MuJoCoRig:
            return "floor-velocity compensation off the MuJoCo rig"
        if controller.floor_velocity != rig.separation_velocity:
            return "floor-velocity compensation on another velocity"
        if controller.friction and controller.stroke_rate != rig.stroke_rate:
            return "guide friction fed forward from another stroke rate"
        if rig.n_floors > 7:
            return "floor-velocity compensation on more than 7 floors (numpy's pairwise sum)"
        inner = controller.controller
    if type(inner) is PassThrough:
        if inner is not controller:
            return "floor-velocity compensation around the ideal interface"
        return None
    if type(inner) is not ForceController:
        return f"controller {type(inner).__name__} (a Python class)"
    if inner.filt._n < 1:
        return "a static controller"
    return None


def compiled_steps(force_loop) -> CompiledSteps | None:
    """The compiled physics samples of ``force_loop``'s rig and controller, or None when
    they run in Python (:func:`not_compiled_reason`)."""
    if not_compiled_reason(force_loop.rig, force_loop.controller, force_loop.check):
        return None
    return CompiledSteps(force_loop)


StepsPerCheck = 100
"""The longest run of :meth:`CompiledSteps.run_steps` (``StructuralSteps.CHECK_EVERY``)."""


def _addr(a: np.ndarray) -> int:
    if not (a.flags.c_contiguous and a.dtype in (np.float64, np.int64)):
        raise ValueError("compiled force loop: a contiguous float64/int64 array expected")
    return int(a.ctypes.data)


class CompiledSteps:
    """The physics samples of one structural step of a :class:`ForceLoop`, compiled.

    Parameters
    ----------
    force_loop : ForceLoop
        Its rig and controller (:func:`not_compiled_reason` must be None for them).

    Use: :meth:`bind` the run's ground motion and records, :meth:`load`, then
    :meth:`step` once per structural step; :meth:`sync` before anything reads the parts'
    scalar states.
    """

    def __init__(self, force_loop):
        from controllers.controller_file import PassThrough
        from controllers.interaction import FloorVelocityCompensation
        from sstt_mj.experimental.actuator import IdealActuator, IdentifiedActuator
        from sstt_mj.experimental.mujoco_rig import MuJoCoRig

        self.force_loop = fl = force_loop
        self.rig, self.controller = rig, ctrl = fl.rig, fl.controller
        self.act = act = rig.actuator
        self.kernel = structural_step
        A = self.A = np.zeros(A_N, dtype=np.int64)
        P = self.P = np.zeros(P_N)
        self.X = np.zeros(X_N)
        I = self.I = np.zeros(I_N, dtype=np.int64)
        A[A_P], A[A_X], A[A_I] = _addr(P), _addr(self.X), _addr(I)
        A[A_STEP1], A[A_STEP2], A[A_DGEMV], A[A_DDOT] = _c_functions()
        self.mujoco = type(rig) is MuJoCoRig
        I[I_RIG] = RIG_MUJOCO if self.mujoco else RIG_TWIN

        # controller
        self.fvc = ctrl if type(ctrl) is FloorVelocityCompensation else None
        inner = ctrl.controller if self.fvc is not None else ctrl
        self.inner = inner
        if type(inner) is PassThrough:
            I[I_CTRL] = CTRL_PASS
        else:
            I[I_CTRL] = CTRL_FLOOR if self.fvc is not None else CTRL_FILTER
            f = inner.filt
            A[A_CM], A[A_CXU], A[A_COUT] = _addr(f._M), _addr(f._xu), _addr(f._out)
            I[I_CN] = f._n
            I[I_HAS_CLIM] = inner.command_limit is not None
            P[P_CLIM] = inner.command_limit or 0.0
        if self.fvc is not None:
            P[P_FGAIN], P[P_FFRIC] = self.fvc.gain, self.fvc.friction
            I[I_HAS_FLIM] = self.fvc.command_limit is not None
            P[P_FLIM] = self.fvc.command_limit or 0.0

        # actuator
        if type(act) is IdentifiedActuator or type(act) is IdealActuator:
            I[I_ACT] = ACT_TF if type(act) is IdentifiedActuator else ACT_IDEAL
            if type(act) is IdentifiedActuator:
                f = act.filt
                A[A_AM], A[A_AXU], A[A_AOUT] = _addr(f._M), _addr(f._xu), _addr(f._out)
                I[I_AN] = f._n
            I[I_HAS_CAP] = act.force_capacity is not None
            P[P_CAP] = act.force_capacity or 0.0
            A[A_DBUF] = _addr(act.delay.buf)
            I[I_DSAMPLES] = act.delay.samples
        else:
            self._hydraulic(act)

        if self.mujoco:
            self._mujoco(rig)
        self._events = np.zeros((EVENT_CAPACITY, 4))
        A[A_EVENTS] = _addr(self._events)
        self.load()

    def _hydraulic(self, act) -> None:
        A, P, I = self.A, self.P, self.I
        p = act.params
        I[I_ACT] = ACT_HYD
        I[I_HSUB] = act.substeps
        I[I_DSAMPLES] = act._nd
        self._hbuf = np.zeros(max(act._nd, 1))
        A[A_DBUF] = _addr(self._hbuf)
        P[P_HA], P[P_HL] = p.piston_area_m2, p.half_stroke_m
        P[P_HVD], P[P_HBETA], P[P_HHS] = p.dead_volume_m3, p.bulk_modulus_pa, act._hs
        P[P_F11:P_G2 + 1] = act._phi
        P[P_HLIM], P[P_HD], P[P_HCL] = p.spool_limit, p.spool_overlap, p.leakage_m3_s_pa
        P[P_HPS], P[P_HPR] = p.supply_pressure_pa, p.return_pressure_pa
        P[P_HKQ], P[P_HDP0], P[P_HLAM] = act._kq, act._dp0, act._lam
        P[P_HRLAM] = 1.0 / math.sqrt(act._lam * act._dp0)
        P[P_HFC], P[P_HVC] = p.coulomb_friction_n, p.coulomb_velocity_m_s
        P[P_HB] = p.viscous_friction_n_s_m

    def _mujoco(self, rig) -> None:
        from sstt_mj.experimental.table import IdealTable

        A, P, I = self.A, self.P, self.I
        d = rig.data
        A[A_M], A[A_D] = rig.model._address, d._address
        for slot, arr in ((A_QPOS, d.qpos), (A_QVEL, d.qvel), (A_CTRL, d.ctrl),
                          (A_SD, d.sensordata), (A_PASSIVE, d.qfrc_passive),
                          (A_BIAS, d.qfrc_bias), (A_CONSTRAINT, d.qfrc_constraint),
                          (A_NOISE, rig._noise), (A_Z, rig._z), (A_SIGMA, rig._sigma)):
            A[slot] = _addr(arr)
        t = rig.table
        if type(t) is IdealTable:
            I[I_TABLE] = TABLE_IDEAL
            self._rnz_k = np.array([k for k, _ in t._r_nz] or [0], dtype=np.int64)
            self._rnz_r = np.array([r for _, r in t._r_nz] or [0.0])
            A[A_RNZ_K], A[A_RNZ_R] = _addr(self._rnz_k), _addr(self._rnz_r)
            I[I_NRNZ] = len(t._r_nz)
            P[P_RPISTON], P[P_RTABLE] = t._r_piston, t._r_table
        else:
            I[I_TABLE] = TABLE_SERVO
            P[P_KP], P[P_KD], P[P_H] = t._kp, t._kd, t._h
        I[I_QP], I[I_VP], I[I_VT] = rig._qp, rig._vp, rig._vt
        I[I_V0] = int(rig.model.joint("story1").dofadr[0])
        I[I_NFLOORS] = rig.n_floors
        I[I_UFORCE], I[I_UTABLE] = rig._u_force, rig._u_table
        I[I_SLOAD], I[I_STABLE] = rig._s_load, rig._s_table
        I[I_NOISY], I[I_NSENS] = rig._noisy, len(rig._sigma)
        self._noisy = bool(rig._noisy)
        I[I_CELL] = (CELL_MOUNT if rig._cell_at_mount else
                     CELL_ROD if rig._rod else CELL_INLINE)
        I[I_VM] = -1 if rig._vm is None else rig._vm
        I[I_STOPS] = rig._stops
        I[I_FRICTION], I[I_SLIMIT] = rig._friction, rig._s_limit
        A[A_APPLIED] = _addr(d.qfrc_applied)
        st = rig._stories
        if st is not None:   # SampledStories: its arrays shared (reset zeroes them in place)
            I[I_NSTORIES] = len(st.params)
            self._story_rows = story_rows(st.params)
            self._story_fh = np.ascontiguousarray(st.fh, dtype=np.float64)
            self._story_q = np.ascontiguousarray(rig._yield_q, dtype=np.int64)
            self._story_v = np.ascontiguousarray(rig._yield_v, dtype=np.int64)
            for slot, arr in ((A_BW, self._story_rows), (A_BZ, st.z), (A_BX, st.x),
                              (A_BE, st.energy), (A_BPEAK, st.peak_drift),
                              (A_BFH, self._story_fh), (A_BYQ, self._story_q),
                              (A_BYV, self._story_v)):
                A[slot] = _addr(arr)
        I[I_APPLIED] = type(t) is IdealTable and t._applied is not None
        P[P_STROKE] = rig._stroke
        P[P_DT] = rig.h
        self.h = rig.h

    # ---- the run --------------------------------------------------------------------------
    def bind(self, ground_accel_fast: np.ndarray, record, substeps: int) -> None:
        """The run's ground motion at the physics rate, its records ``(reference, command,
        force)`` (kept alive here while bound) and the samples of a structural step."""
        rows = max(EVENT_CAPACITY, int(substeps) // 2 + 2)
        if len(self._events) < rows:
            self._events = np.zeros((rows, 4))
            self.A[A_EVENTS] = _addr(self._events)
        ag = np.ascontiguousarray(ground_accel_fast, dtype=np.float64)
        ref, cmd, force = record
        self._bound = (ag, ref, cmd, force)
        A = self.A
        A[A_AG], A[A_REF], A[A_CMD], A[A_FORCE] = (_addr(ag), _addr(ref), _addr(cmd),
                                                   _addr(force))
        self._ag = ag
        if self.mujoco:   # the noise of a structural step's samples, drawn at once
            self._zbuf = np.zeros((int(substeps), len(self.rig._sigma)))
            self.A[A_ZBUF] = _addr(self._zbuf)

    def step(self, reference: float, at: int, substeps: int) -> float:
        """The ``substeps`` physics samples after sample ``at`` (the ground motion's
        ``at + 1 .. at + substeps`` as the table's targets, records written at those
        indices) under ``reference``; returns the last command."""
        X = self.X
        rig = self.rig
        if self.mujoco:
            if self._noisy:   # the rig's generator, drawn in the Python path's order
                rig._rng.standard_normal(out=self._zbuf[:substeps])
            u = self.kernel(self.A, reference, at, substeps)
            rig._force = X.item(X_FORCE)
            rig._steps += substeps
            if self.I.item(I_EVC):
                self._move_events()
        else:
            X[X_STROKE], X[X_RATE] = rig.stroke, rig.stroke_rate
            u = self.kernel(self.A, reference, at, substeps)
            force = self.act.force = X.item(X_AFORCE)
            rig._structural_step(force, self._ag.item(at + substeps))
        self._last = (u, at + substeps)
        return u

    def _move_events(self) -> None:
        n = int(self.I[I_EVC])
        for time_s, side, v, peak in self._events[:n].tolist():
            self.rig._events.append({"time_s": time_s, "side": "+" if side > 0 else "-",
                                     "impact_velocity_m_s": v, "peak_force_n": peak})
        self.I[I_EVC] = 0

    # ---- the parts' states ------------------------------------------------------------------
    def load(self) -> None:
        """The parts' scalar states into the arrays (after a reset or a Python step)."""
        X, I, act = self.X, self.I, self.act
        inner = self.inner
        if I[I_CTRL] != CTRL_PASS:
            I[I_CSAT] = inner.saturated_samples
        if self.fvc is not None:
            I[I_FSAT] = self.fvc._clamped
        X[X_AFORCE] = act.force
        I[I_ACLAMPED] = act.clamped_samples
        if I[I_ACT] == ACT_HYD:
            X[X_HP1], X[X_HP2], X[X_HX], X[X_HXD] = act.p1, act.p2, act.spool, act._spool_rate
            X[X_HPF], X[X_HROD] = act.pressure_force, act.rod_force
            X[X_HPEAKOUT] = act.peak_outside_stroke_m
            X[X_HPEAKP], X[X_HLOWP] = act.peak_pressure_pa, act.lowest_pressure_pa
            I[I_HSAT], I[I_HOUT] = act.spool_saturated_samples, act.out_of_stroke_samples
            I[I_DK] = act._k
            self._hbuf[:] = act._buf
        else:
            I[I_DK] = act.delay.k
        if self.mujoco:
            rig = self.rig
            X[X_FORCE], X[X_LVDT], X[X_SLAB] = rig._force, rig._table_lvdt, rig._slab
            X[X_SEAL] = rig._seal
            X[X_TIME] = rig.data.time
            if I[I_TABLE] == TABLE_SERVO:
                X[X_XG], X[X_VG] = rig.table._xg, rig.table._vg
            o = rig._open
            I[I_OPEN] = o is not None
            if o is not None:
                X[X_OPEN_T], X[X_OPEN_V] = o["time_s"], o["impact_velocity_m_s"]
                X[X_OPEN_SIDE] = 1.0 if o["side"] == "+" else -1.0
                X[X_OPEN_PEAK] = o["peak_force_n"]
            I[I_EVC] = 0
        else:
            X[X_FORCE] = act.force

    def sync(self) -> None:
        """The arrays' scalar states back into the parts (the rig, its actuator, the
        controller, the force loop's last command)."""
        X, I, act = self.X.tolist(), self.I.tolist(), self.act
        if I[I_CTRL] != CTRL_PASS:
            self.inner.saturated_samples = I[I_CSAT]
        if self.fvc is not None:
            self.fvc._clamped = I[I_FSAT]
        act.force, act.clamped_samples = X[X_AFORCE], I[I_ACLAMPED]
        if I[I_ACT] == ACT_HYD:
            act.p1, act.p2, act.spool, act._spool_rate = (X[X_HP1], X[X_HP2], X[X_HX],
                                                          X[X_HXD])
            act.pressure_force, act.rod_force = X[X_HPF], X[X_HROD]
            act.peak_outside_stroke_m = X[X_HPEAKOUT]
            act.peak_pressure_pa, act.lowest_pressure_pa = X[X_HPEAKP], X[X_HLOWP]
            act.spool_saturated_samples, act.out_of_stroke_samples = I[I_HSAT], I[I_HOUT]
            act._k = I[I_DK]
            act._buf[:] = self._hbuf.tolist()
        else:
            act.delay.k = I[I_DK]
        if self.mujoco:
            rig = self.rig
            rig._force, rig._table_lvdt, rig._slab = X[X_FORCE], X[X_LVDT], X[X_SLAB]
            rig._seal = X[X_SEAL]
            if I[I_TABLE] == TABLE_SERVO:
                rig.table._xg, rig.table._vg = X[X_XG], X[X_VG]
            if I[I_EVC]:
                self._move_events()
            rig._open = ({"time_s": X[X_OPEN_T], "side": "+" if X[X_OPEN_SIDE] > 0 else "-",
                          "impact_velocity_m_s": X[X_OPEN_V], "peak_force_n": X[X_OPEN_PEAK]}
                         if I[I_OPEN] else None)
        last = getattr(self, "_last", None)
        if last is not None:
            fl = self.force_loop
            fl.command, fl.table_accel = last[0], self._ag.item(last[1])

    # ---- whole structural steps on the twin ----------------------------------------------
    def whole_steps_reason(self, steps) -> str | None:
        """Why the structural side of the twin's steps runs in Python (``steps``: the run's
        :class:`~sstt_mj.coupling.loop.StructuralSteps`), or None when :meth:`run_steps`
        covers it: the linear twin, the linear Newmark computational floors, no
        compensator or one :func:`_compensator_kind` knows, no cylinder to leave."""
        from sstt_mj.computational import ComputationalSubstructure
        from sstt_mj.structure.newmark import Newmark

        comp = steps.comp
        if not self.mujoco and type(self.rig.nm) is not Newmark:
            return "the twin's floors yield"
        if type(comp) is not ComputationalSubstructure or type(comp.nm) is not Newmark:
            return "computational floors other than the linear Newmark ones"
        if steps.compensator is not None and _compensator_kind(steps.compensator) is None:
            return "a compensator of another type runs in Python"
        if steps.left_cylinder is not None and self.I[I_ACT] != ACT_HYD:
            return "a cylinder check of another actuator"
        return None

    def bind_steps(self, steps, H) -> None:
        """The twin's and the computational floors' integrators and the histories ``H``
        for :meth:`run_steps` (after :meth:`bind`)."""
        from sstt_mj.experimental.hydraulic import CYLINDER_TOLERANCE_M

        A, P, I, rig, comp = self.A, self.P, self.I, self.rig, steps.comp
        ni, nc = rig.n_floors, comp.sub.ndof
        I[I_TNI], I[I_TNC] = ni, nc
        P[P_TLIMSQ] = steps._limit_sq
        self._tmp = (np.zeros(3 * max(ni, nc)), np.zeros(3 * max(ni, nc)))
        self._comp = comp
        if self.mujoco:
            S = len(self._zbuf)
            rows = StepsPerCheck * (S // 2 + 1) + 2
            if len(self._events) < rows:
                self._events = np.zeros((rows, 4))
                A[A_EVENTS] = _addr(self._events)
            self._zbuf = np.zeros((StepsPerCheck * S, len(rig._sigma)))
            A[A_ZBUF] = _addr(self._zbuf)
            self._sacc = np.ascontiguousarray(rig._s_accel, dtype=np.int64)
            I[I_Q0] = int(rig.model.joint("story1").qposadr[0])
            I[I_STACC], I[I_SPISTON] = rig._s_table_accel, rig._s_piston
            I[I_LEFT] = steps.left_cylinder is not None
            if I[I_LEFT]:
                P[P_TLBOUND] = self.act.cylinder_half_length_m + CYLINDER_TOLERANCE_M
            twin = ((A_SUMB, rig._sum_below), (A_SU, rig._u), (A_SV, rig._v), (A_SA, rig._a),
                    (A_SACC, self._sacc))
        else:
            P[P_TDT], P[P_TCMS] = rig.dt, rig.cms_mass
            twin = ((A_TA, rig.nm.A), (A_TB, rig.nm.B), (A_TIN, rig._in))
        parts = twin + ((A_CA, comp.nm.A),
                 (A_CB, comp.nm.B), (A_CIN, comp._in), (A_SHEAR_ROW, comp.shear_row),
                 (A_TMP1, self._tmp[0]), (A_TMP2, self._tmp[1]), (A_HU, H.u), (A_HV, H.v),
                 (A_HA, H.a_abs), (A_HTABLE, H.table_accel), (A_HSEP, H.separation_accel),
                 (A_HCBA, H.computational_base_accel), (A_HSHEAR, H.base_shear),
                 (A_HREF, H.reference_force), (A_HACH, H.achieved_force),
                 (A_HSTROKE, H.stroke), (A_HCMD, H.command))
        for slot, arr in parts:
            A[slot] = _addr(arr)
        self._H = H
        self._bind_compensator(steps.compensator)

    def _bind_compensator(self, k) -> None:
        """The compensator's arrays (shared) and parameters for :func:`twin_steps`."""
        A, P, I = self.A, self.P, self.I
        I[I_KIND] = kind = COMP_NONE if k is None else _compensator_kind(k)
        self._kpart = k
        if kind == COMP_NONE:
            return
        if kind == COMP_ADAPTIVE:
            I[I_KADAPT] = bool(k.adapt)
            P[P_KC1], P[P_KC2] = k.tau / k.dt, (k.tau / k.dt) ** 2   # as _regressor
            P[P_KFORGET], P[P_KCAP] = k.forgetting, k.trace_cap
            parts = ((A_KTHETA, k.theta), (A_KPM, k.P), (A_KR, k.R), (A_KF, k.f),
                     (A_KPHI, k.phi), (A_KPPHI, k.Pphi), (A_KK, k._k),
                     (A_KOUTER, k._outer), (A_KLO, k.lo), (A_KHI, k.hi))
        else:
            pred = k.predictor if kind == COMP_FEEDFORWARD else k
            I[I_KORDER] = pred.order
            P[P_KGAIN] = pred.gain
            parts = ((A_KW, pred.weights), (A_KBUF, pred.buf))
            if kind == COMP_FEEDFORWARD:
                f = k.filter
                I[I_KFN] = f._n
                parts += ((A_KM, f._M), (A_KXU, f._xu), (A_KOUT, f._out))
        for slot, arr in parts:
            A[slot] = _addr(arr)

    def _load_compensator(self) -> None:
        """The compensator's scalar states into the arrays (before :func:`twin_steps`)."""
        kind, k = self.I[I_KIND], self._kpart
        if kind == COMP_ADAPTIVE:
            self.I[I_KN] = k._n
            self.X[X_KRPREV], self.X[X_KPEAK] = k.r_prev, k.peak
        elif kind != COMP_NONE:
            self.I[I_KN] = (k.predictor if kind == COMP_FEEDFORWARD else k)._n

    def _sync_compensator(self) -> None:
        """The arrays' compensator scalar states back into it (after :func:`twin_steps`)."""
        kind, k = self.I.item(I_KIND), self._kpart
        if kind == COMP_ADAPTIVE:
            k._n = self.I.item(I_KN)
            k.r_prev, k.peak = self.X.item(X_KRPREV), self.X.item(X_KPEAK)
        elif kind != COMP_NONE:
            (k.predictor if kind == COMP_FEEDFORWARD else k)._n = self.I.item(I_KN)

    def run_steps(self, n0: int, n1: int, substeps: int) -> int:
        """Structural steps ``n0 .. n1 - 1`` whole (:func:`twin_steps`); returns ``n1``,
        or ``-m`` when the divergence test of step ``m`` failed (steps up to ``m``
        recorded: the caller looks at it as :meth:`StructuralSteps.finish` does)."""
        A, X, rig, comp = self.A, self.X, self.rig, self._comp
        comp.nm.state = np.ascontiguousarray(comp.nm.state, dtype=np.float64)
        A[A_CZ] = _addr(comp.nm.state)
        self._load_compensator()
        if self.mujoco:
            if self._noisy:   # the chunk's noise, in the Python path's order
                state = rig._rng.bit_generator.state
                rig._rng.standard_normal(out=self._zbuf[:(n1 - n0) * substeps])
            m = twin_steps(A, n0, n1, substeps)
            done = abs(m)
            if self._noisy and done < n1:   # stopped early: draw only what was used
                rig._rng.bit_generator.state = state
                rig._rng.standard_normal(out=self._zbuf[:(done - n0) * substeps])
            rig._force = X.item(X_FORCE)
            rig._steps += (done - n0) * substeps
            rig._sampled_at = -1
            if self.I.item(I_EVC):
                self._move_events()
        else:
            rig.nm.state = np.ascontiguousarray(rig.nm.state, dtype=np.float64)
            A[A_TZ] = _addr(rig.nm.state)
            X[X_STROKE], X[X_RATE] = rig.stroke, rig.stroke_rate
            X[X_TMRA], X[X_TTABLE] = rig._mass_rel_accel, rig.table_accel
            m = twin_steps(A, n0, n1, substeps)
            x = X.tolist()
            rig.stroke, rig.stroke_rate = x[X_STROKE], x[X_RATE]
            rig._mass_rel_accel, rig.table_accel = x[X_TMRA], x[X_TTABLE]
            self.act.force = x[X_AFORCE]
            done = abs(m)
        self._sync_compensator()
        if done > n0:
            self._last = (self._H.command.item(done), done * substeps)
        return m

    def peak_outside_stroke(self) -> float:
        """The hydraulic actuator's largest stroke outside the cylinder so far [m]."""
        return self.X.item(X_HPEAKOUT)
