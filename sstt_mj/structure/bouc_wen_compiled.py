"""The Bouc-Wen stories' arithmetic compiled with numba, and numpy's BLAS and LAPACK by address.

The updates of ``z`` of :mod:`sstt_mj.structure.bouc_wen` (:func:`bw_update_z`, backward
Euler; :func:`bw_update_z_trapezoidal`; the Baber-Noori degradation of
:func:`bw_update`), the Newton step of its ``HystereticNewmark``
(:func:`hysteretic_newmark_step`, :class:`CompiledNewmark`) and the loop of
``BoucWenStory.response`` (:func:`bw_response_z`), each with the same floating-point
operations in the same order as the Python code, so the numbers are the same to the bit
(``tests/test_compiled_yielding.py``). The matrix products and solves go through the very
routines numpy calls: ``cblas_dgemv`` and LAPACK's ``dgesv`` of NumPy's bundled OpenBLAS
(:func:`gemv_reason`, :func:`lapack_reason` check them against numpy). The compiled force
loop (:mod:`sstt_mj.coupling.compiled`) builds on these. It imports nothing of sstt_mj, so
the structure package can use it without a cycle. ``SSTT_PYTHON_LOOP=1`` keeps the Python
code everywhere.
"""

from __future__ import annotations

import ctypes
import math
import os
from pathlib import Path

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

ENV_PYTHON_LOOP = "SSTT_PYTHON_LOOP"
"""Set to 1 to run the force loop and the Bouc-Wen steps in Python (the reference path)."""


def python_forced() -> bool:
    """``SSTT_PYTHON_LOOP`` is set (to anything but 0)."""
    return os.environ.get(ENV_PYTHON_LOOP, "").strip() not in ("", "0")


(BW_XY, BW_N, BW_BETA, BW_GAMMA, BW_DNU, BW_DETA, BW_ALPHA, BW_DEGRADING, BW_TRAP,
 BW_LEN) = range(10)
"""A Bouc-Wen story's row of parameters (``x_y, n, beta, gamma, delta_nu, delta_eta,
alpha``, degrading and trapezoidal as 0/1)."""


def _numpy_blas(name: str) -> int:
    """The address of the BLAS function ``name`` of NumPy's own OpenBLAS (64-bit integers),
    the one ``numpy.dot`` and ``@`` call (:func:`blas_reason` checks that they do)."""
    libs = Path(np.__file__).parent.parent / "numpy.libs"
    for path in sorted(libs.glob("libscipy_openblas64_*.so*")):
        fn = getattr(ctypes.CDLL(str(path)), name, None)
        if fn is not None:
            return ctypes.cast(fn, ctypes.c_void_p).value
    raise OSError(f"NumPy's bundled OpenBLAS ({name}) was not found")



@intrinsic
def _dgemv(typingctx, fn, rows, cols, a, x, y):
    """``y = A x`` (``A`` row-major, ``rows x cols``, at address ``a``) by the
    ``cblas_dgemv`` (64-bit integers) at address ``fn``: row-major, no transpose, as
    ``numpy.dot`` calls it."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64, types.int64,
                     types.int64)

    def codegen(context, builder, signature, args):
        i32, i64, f64 = ir.IntType(32), ir.IntType(64), ir.DoubleType()
        p = f64.as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [i32, i32, i64, i64, f64, p, i64, p, i64, f64,
                                               p, i64])
        inc = ir.Constant(i64, 1)
        builder.call(builder.inttoptr(args[0], fnty.as_pointer()),
                     [ir.Constant(i32, 101), ir.Constant(i32, 111), args[1], args[2],
                      ir.Constant(f64, 1.0), builder.inttoptr(args[3], p), args[2],
                      builder.inttoptr(args[4], p), inc, ir.Constant(f64, 0.0),
                      builder.inttoptr(args[5], p), inc])
        return context.get_dummy_value()
    return sig, codegen




@numba.njit(cache=True)
def _gemv_of(fn, M, x, y):
    """``y = M x`` by the ``cblas_dgemv`` at address ``fn`` (the self-test of
    :func:`blas_reason`)."""
    _dgemv(fn, M.shape[0], M.shape[1], M.ctypes.data, x.ctypes.data, y.ctypes.data)



def gemv_reason() -> str | None:
    """None when numpy's ``cblas_dgemv`` is found and gives ``numpy.dot``'s products to the
    bit (random products of the loop's sizes), else why not."""
    try:
        fn = _numpy_blas("scipy_cblas_dgemv64_")
    except (OSError, AttributeError) as exc:
        return f"the C functions were not found ({exc})"
    rng = np.random.default_rng(16)
    for rows in range(2, 12):
        M = rng.standard_normal((rows + 1, rows))
        x = rng.standard_normal(rows)
        y = np.zeros(rows + 1)
        _gemv_of(fn, M, x, y)
        if not (np.array_equal(y, np.dot(M, x)) and np.array_equal(y, M @ x)):
            return "numpy.dot does not use the BLAS routine found (its sums differ)"
    return None


# ---- Bouc-Wen stories (sstt_mj.structure.bouc_wen, the same operations in the same order) -----
@numba.njit(cache=True)
def _pymin(a, b):
    """Python's ``min(a, b)`` (the first unless the second is smaller)."""
    return b if b < a else a


@numba.njit(cache=True)
def _pymax(a, b):
    """Python's ``max(a, b)`` (the first unless the second is larger)."""
    return b if b > a else a


@numba.njit(cache=True)
def bw_update_z(z0, dx, x_y, n, beta, gamma, nu, eta):
    """:func:`sstt_mj.structure.bouc_wen.update_z` (backward Euler): ``(z1, dz1/dx1)``."""
    h = dx / x_y / eta
    z_env = nu ** (-1.0 / n)
    if h > 0:
        lo, hi = _pymin(z0, z_env), _pymax(z0, z_env)
    elif h < 0:
        lo, hi = _pymin(z0, -z_env), _pymax(z0, -z_env)
    else:
        return z0, (1.0 - abs(z0) ** n * (gamma + beta) * nu) / (x_y * eta)
    z, tol = z0, 1e-15 * (abs(z0) + abs(h))
    for _ in range(100):
        az = abs(z)
        psi = (gamma + beta if h * z >= 0 else gamma - beta) * nu
        azn = az ** n
        g = z - z0 - h * (1.0 - azn * psi)
        dg = 1.0 + h * n * az ** (n - 1) * math.copysign(psi, z)
        if g > 0:
            hi = z
        else:
            lo = z
        if abs(g) <= tol or hi - lo <= tol:
            break
        zn = z - g / dg if dg > 0 else 0.5 * (lo + hi)
        z = zn if lo < zn and zn < hi else 0.5 * (lo + hi)
    az = abs(z)
    psi = (gamma + beta if h * z >= 0 else gamma - beta) * nu
    dg = 1.0 + h * n * az ** (n - 1) * math.copysign(psi, z)
    return z, (1.0 - az ** n * psi) / (x_y * eta * dg)


@numba.njit(cache=True)
def _bw_f(z, h, n, beta, gamma, nu):
    """The law's ``f(z)`` of ``_trapezoid_z``."""
    return 1.0 - abs(z) ** n * (gamma + beta if h * z >= 0 else gamma - beta) * nu


@numba.njit(cache=True)
def _bw_trapezoid(z0, h, n, beta, gamma, nu, z_env):
    """``bouc_wen._trapezoid_z``: ``(in bracket, z1, dz1/dz0, dz1/dh)``."""
    half, f0 = 0.5 * h, _bw_f(z0, h, n, beta, gamma, nu)
    target = z_env if h > 0 else -z_env
    lo, hi = _pymin(z0, target), _pymax(z0, target)
    if not (lo - z0 - half * (f0 + _bw_f(lo, h, n, beta, gamma, nu)) <= 0
            and 0 <= hi - z0 - half * (f0 + _bw_f(hi, h, n, beta, gamma, nu))):
        return False, 0.0, 0.0, 0.0
    z, tol = z0, 1e-15 * (abs(z0) + abs(h))
    for _ in range(100):
        az = abs(z)
        psi = (gamma + beta if h * z >= 0 else gamma - beta) * nu
        g = z - z0 - half * (f0 + 1.0 - az ** n * psi)
        dg = 1.0 + half * n * az ** (n - 1) * math.copysign(psi, z)
        if g > 0:
            hi = z
        else:
            lo = z
        if abs(g) <= tol or hi - lo <= tol:
            break
        zn = z - g / dg if dg > 0 else 0.5 * (lo + hi)
        z = zn if lo < zn and zn < hi else 0.5 * (lo + hi)
    psi = (gamma + beta if h * z >= 0 else gamma - beta) * nu
    dg = 1.0 + half * n * abs(z) ** (n - 1) * math.copysign(psi, z)
    psi0 = (gamma + beta if h * z0 >= 0 else gamma - beta) * nu
    d0 = 1.0 - half * n * abs(z0) ** (n - 1) * math.copysign(psi0, z0)
    return True, z, d0 / dg, 0.5 * (f0 + _bw_f(z, h, n, beta, gamma, nu)) / dg


@numba.njit(cache=True)
def bw_update_z_trapezoidal(z0, dx, x_y, n, beta, gamma, nu, eta):
    """:func:`sstt_mj.structure.bouc_wen.update_z_trapezoidal`: ``(z1, dz1/dx1)``."""
    h = dx / x_y / eta
    z_env = nu ** (-1.0 / n)
    if h == 0:
        return z0, (1.0 - abs(z0) ** n * (gamma + beta) * nu) / (x_y * eta)
    m = max(1, math.ceil(abs(h) * n * nu / z_env))
    hs, z, dz_dx = h / m, z0, 0.0
    for _ in range(m):
        ok, z1, dz0, dz_dh = _bw_trapezoid(z, hs, n, beta, gamma, nu, z_env)
        if not ok:   # backward Euler
            z1, t = bw_update_z(z, hs * x_y * eta, x_y, n, beta, gamma, nu, eta)
            psi = (gamma + beta if hs * z1 >= 0 else gamma - beta) * nu
            dz0 = 1.0 / (1.0 + hs * n * abs(z1) ** (n - 1) * math.copysign(psi, z1))
            dz_dh = t * x_y * eta
        z = z1
        dz_dx = dz_dx * dz0 + dz_dh / (m * x_y * eta)
    return z, dz_dx


@numba.njit(cache=True)
def bw_energy_increment(b, z0, z1, dx):
    """``BoucWen.energy_increment`` of the story row ``b``."""
    return (1 - b[BW_ALPHA]) * 0.5 * (z0 + z1) * dx / b[BW_XY]


@numba.njit(cache=True)
def bw_update(b, z0, dx, energy):
    """One story's update of ``z`` over ``dx`` from ``(z0, energy)``: ``BoucWen.nu_eta_over``
    then its ``update`` (``b``: the story's row, :data:`BW_LEN`); ``(z1, dz1/dx1)``."""
    nu, eta = 1.0, 1.0
    if b[BW_DEGRADING]:
        if b[BW_TRAP]:
            energy = energy + 0.5 * bw_energy_increment(b, z0, z0, dx)
        nu, eta = 1.0 + b[BW_DNU] * energy, 1.0 + b[BW_DETA] * energy
    if b[BW_TRAP]:
        return bw_update_z_trapezoidal(z0, dx, b[BW_XY], b[BW_N], b[BW_BETA], b[BW_GAMMA],
                                       nu, eta)
    return bw_update_z(z0, dx, b[BW_XY], b[BW_N], b[BW_BETA], b[BW_GAMMA], nu, eta)




@intrinsic
def _gesv(typingctx, fn, n, nrhs, a, lda, ipiv, b, ldb, info):
    """LAPACK ``dgesv(n, nrhs, a, lda, ipiv, b, ldb, info)`` (Fortran: every argument an
    address; 64-bit integers) at address ``fn``: the routine ``numpy.linalg.solve`` calls."""
    sig = types.void(*([types.int64] * 9))

    def codegen(context, builder, signature, args):
        i64, f64 = ir.IntType(64), ir.DoubleType()
        pi, pf = i64.as_pointer(), f64.as_pointer()
        kinds = [pi, pi, pf, pi, pi, pf, pi, pi]
        fnty = ir.FunctionType(ir.VoidType(), kinds)
        builder.call(builder.inttoptr(args[0], fnty.as_pointer()),
                     [builder.inttoptr(v, t) for v, t in zip(args[1:], kinds)])
        return context.get_dummy_value()
    return sig, codegen


@numba.njit(cache=True)
def _solve_of(fn, A, b, x):
    """``x = numpy.linalg.solve(A, b)`` as numpy does it: ``A`` copied in column order,
    ``b`` into ``x``, LAPACK's ``dgesv`` at address ``fn``; returns its ``info``."""
    n = A.shape[0]
    a = np.empty(n * n)
    for i in range(n):
        for j in range(n):
            a[j * n + i] = A[i, j]
    for i in range(n):
        x[i] = b[i]
    ints = np.empty(n + 5, dtype=np.int64)
    ints[0], ints[1], ints[2], ints[3], ints[4] = n, 1, n, n, 0
    base = ints.ctypes.data
    _gesv(fn, base, base + 8, a.ctypes.data, base + 16, base + 40, x.ctypes.data, base + 24,
          base + 32)
    return ints[4]


@numba.njit(cache=True)
def _max_abs(a, n):
    """``numpy.max(numpy.abs(a[:n]))`` (NaN if any is NaN)."""
    m = abs(a[0])
    if m != m:
        return m
    for i in range(1, n):
        v = abs(a[i])
        if v != v:
            return v
        if v > m:
            m = v
    return m


@numba.njit(cache=True)
def _tt(idx, v, out, nd):
    """``out = T^T v``: story ``m`` (drift ``u_j - u_{j-1}``, ``j = idx[m]``) adds ``v[m]``
    to dof ``j`` and takes it from dof ``j - 1`` (at most two terms a dof: any order of
    the sum is the same number)."""
    for i in range(nd):
        out[i] = 0.0
    for m in range(len(idx)):
        j = idx[m]
        out[j] += v[m]
        if j > 0:
            out[j - 1] -= v[m]


@numba.njit(cache=True)
def hysteretic_newmark_step(fns, M, C, S, S_inv, loads, inputs, state, zs, xs, energy, idx,
                            bw, fh, coef, max_iter, out_state, out_z, out_x, out_energy,
                            info):
    """``HystereticNewmark.step`` (sstt_mj.structure.bouc_wen), the same operations in the
    same order: the products through numpy's BLAS ``dgemv`` and LAPACK ``dgesv`` (``fns``:
    their addresses), ``T`` and ``T^T`` summed directly (at most two terms of +-1).
    ``coef``: ``dt, c1, c2, (0.5 - beta) dt^2, (1 - gamma) dt, gamma dt, TOL``. Returns the
    iterations, -1 when they did not converge (``out_x``, ``info[3:]`` the residual;
    ``info[:3]``: ``r_tol, du_norm, u_tol``), -2 for a singular tangent."""
    gemv, gesv = fns[0], fns[1]
    nd, ny, ni = M.shape[0], len(idx), loads.shape[1]
    dt, c1, c2, cu, cv, gdt, tol = (coef[0], coef[1], coef[2], coef[3], coef[4], coef[5],
                                    coef[6])
    u0, v0, a0 = state[:nd], state[nd:2 * nd], state[2 * nd:]
    p, uh, vh = np.empty(nd), np.empty(nd), np.empty(nd)
    t1, t2, t3 = np.empty(nd), np.empty(nd), np.empty(nd)
    _dgemv(gemv, nd, ni, loads.ctypes.data, inputs.ctypes.data, p.ctypes.data)
    for i in range(nd):
        uh[i] = u0[i] + dt * v0[i] + cu * a0[i]
        vh[i] = v0[i] + cv * a0[i]
    _dgemv(gemv, nd, nd, M.ctypes.data, uh.ctypes.data, t1.ctypes.data)
    _dgemv(gemv, nd, nd, C.ctypes.data, uh.ctypes.data, t2.ctypes.data)
    _dgemv(gemv, nd, nd, C.ctypes.data, vh.ctypes.data, t3.ctypes.data)
    q = np.empty(nd)
    for i in range(nd):
        q[i] = p[i] + c1 * t1[i] + c2 * t2[i] - t3[i]
    hz = np.empty(ny)
    for m in range(ny):
        hz[m] = fh[m] * zs[m]
    _tt(idx, hz, t1, nd)
    w = np.empty(nd)
    for i in range(nd):
        w[i] = q[i] - t1[i]
    u = np.empty(nd)
    _dgemv(gemv, nd, nd, S_inv.ctypes.data, w.ctypes.data, u.ctypes.data)
    r_tol = tol * _max_abs(q, nd)
    du_norm = np.inf
    x, z1, kt = out_x, out_z, np.empty(ny)
    r, du, KT = np.empty(nd), np.empty(nd), np.empty((nd, nd))
    it = 0
    while True:
        for m in range(ny):
            j = idx[m]
            x[m] = u[j] - u[j - 1] if j > 0 else u[j]
        for m in range(ny):
            dx = x[m] - xs[m]
            zm, dz = bw_update(bw[m], zs[m], dx, energy[m])
            z1[m] = zm
            kt[m] = fh[m] * dz
        for m in range(ny):
            hz[m] = fh[m] * z1[m]
        _dgemv(gemv, nd, nd, S.ctypes.data, u.ctypes.data, t1.ctypes.data)
        _tt(idx, hz, t2, nd)
        for i in range(nd):
            r[i] = t1[i] + t2[i] - q[i]
        u_tol = tol * _max_abs(u, nd)
        r_norm = _max_abs(r, nd)
        if r_norm <= r_tol and du_norm <= u_tol:
            break
        if it == max_iter:
            info[0], info[1], info[2] = r_tol, du_norm, u_tol
            for i in range(nd):
                info[3 + i] = r[i]
            return -1
        for i in range(nd):   # S + T^T diag(kt) T
            for k in range(nd):
                KT[i, k] = 0.0
        for m in range(ny):
            j = idx[m]
            KT[j, j] += kt[m]
            if j > 0:
                KT[j - 1, j - 1] += kt[m]
                KT[j, j - 1] -= kt[m]
                KT[j - 1, j] -= kt[m]
        for i in range(nd):
            for k in range(nd):
                KT[i, k] = S[i, k] + KT[i, k]
            w[i] = -r[i]
        if _solve_of(gesv, KT, w, du) > 0:
            return -2
        for i in range(nd):
            u[i] = u[i] + du[i]
        du_norm = _max_abs(du, nd)
        it += 1
    for i in range(nd):
        a1 = c1 * (u[i] - uh[i])
        out_state[i] = u[i]
        out_state[nd + i] = vh[i] + gdt * a1
        out_state[2 * nd + i] = a1
    for m in range(ny):
        out_energy[m] = energy[m] + bw_energy_increment(bw[m], zs[m], z1[m], x[m] - xs[m])
    return it


def lapack_reason() -> str | None:
    """None when LAPACK's ``dgesv`` found gives ``numpy.linalg.solve``'s solutions to the
    bit (random systems of the sizes of a building), else why not."""
    try:
        fn = _numpy_blas("scipy_dgesv_64_")
    except (OSError, AttributeError) as exc:
        return f"LAPACK's dgesv was not found ({exc})"
    rng = np.random.default_rng(17)
    for n in range(1, 12):
        A = rng.standard_normal((n, n)) + n * np.eye(n)
        b = rng.standard_normal(n)
        x = np.empty(n)
        if _solve_of(fn, A, b, x) != 0 or not np.array_equal(x, np.linalg.solve(A, b)):
            return "numpy.linalg.solve does not use the LAPACK routine found"
    return None


class CompiledNewmark:
    """:meth:`HystereticNewmark.step` compiled (:func:`hysteretic_newmark_step`), for
    one integrator ``nm``; :func:`compiled_newmark` says whether it can be."""

    def __init__(self, nm):
        self.nm = nm
        self.fns = np.array([_numpy_blas("scipy_cblas_dgemv64_"),
                             _numpy_blas("scipy_dgesv_64_")],
                            dtype=np.int64)
        self.idx = np.array(nm.idx, dtype=np.int64)
        self.bw = story_rows(nm.params)
        self.fh = np.array(nm.fh, dtype=np.float64)
        dt, beta, gamma = nm.dt, nm.beta, nm.gamma
        self.coef = np.array([dt, nm.c1, nm.c2, (0.5 - beta) * dt**2, (1 - gamma) * dt,
                              gamma * dt, nm.TOL])
        self.info = np.zeros(3 + nm.ndof)

    def step(self, inputs, commit: bool):
        """What ``HystereticNewmark.step(inputs, commit)`` does and returns."""
        nm = self.nm
        nd, ny = nm.ndof, len(self.idx)
        self.coef[6] = nm.TOL   # TOL and MAX_ITER read at every step, as the Python step does
        state, z, x, energy = np.empty(3 * nd), np.empty(ny), np.empty(ny), np.empty(ny)
        it = hysteretic_newmark_step(
            self.fns, nm.M, nm.C, nm.S, nm.S_inv, nm.loads,
            np.ascontiguousarray(inputs, dtype=np.float64), nm.state, nm.z, nm.x, nm.energy,
            self.idx, self.bw, self.fh, self.coef, nm.MAX_ITER, state, z, x, energy,
            self.info)
        if it == -2:
            raise np.linalg.LinAlgError("Singular matrix")
        if it < 0:
            i = self.info
            nm._fail(x, nm.x, i[3:].copy(), i[0], i[1], i[2])
        nm.last_iterations = it
        if commit:
            nm.state, nm.z, nm.x, nm.energy = state, z, x, energy
            nm.steps += 1
            return nm.state
        nm.trial_z = z
        return state


def compiled_newmark(nm) -> CompiledNewmark | None:
    """The compiled step of the hysteretic Newmark integrator ``nm``, or None where it runs
    in Python: ``SSTT_PYTHON_LOOP`` set, its matrices not C-ordered float64, or numpy's
    BLAS or LAPACK not the routines found (:func:`blas_reason`, :func:`lapack_reason`)."""
    if python_forced() or not nm.idx:
        return None
    for a in (nm.M, nm.C, nm.S, nm.S_inv, nm.loads, nm.state):
        if not (a.flags.c_contiguous and a.dtype == np.float64):
            return None
    if gemv_reason() or lapack_reason():
        return None
    return CompiledNewmark(nm)


@numba.njit(cache=True)
def bw_response_z(b, x, z):
    """``z`` of ``BoucWenStory.response`` along the drifts ``x`` (story row ``b``) into
    ``z`` (``z[0] = 0``), the same operations in the same order."""
    zk = ek = 0.0
    z[0] = 0.0
    for k in range(1, len(x)):
        dx = x[k] - x[k - 1]
        z0 = zk
        zk = bw_update(b, zk, dx, ek)[0]
        if b[BW_DEGRADING]:
            ek += bw_energy_increment(b, z0, zk, dx)
        z[k] = zk


def compiled_response():
    """:func:`bw_response_z`, or None where ``SSTT_PYTHON_LOOP`` keeps Python."""
    return None if python_forced() else bw_response_z


def story_rows(params) -> np.ndarray:
    """The :data:`BW_LEN` parameters of each ``BoucWen`` of ``params``, one row each."""
    rows = np.zeros((len(params), BW_LEN))
    for row, p in zip(rows, params):
        row[:] = (p.yield_drift, p.n, p.beta, p.gamma, p.delta_nu, p.delta_eta,
                  p.post_yield_ratio, p.degrading, p.integration == "trapezoidal")
    return rows


