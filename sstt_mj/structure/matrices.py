"""A general linear computational substructure from mass, stiffness and damping matrices.

The model
---------
The computational substructure has ``nd`` degrees of freedom ``y``, measured relative to
the separation floor ``i`` (its base). Floor ``i``'s absolute acceleration ``a_i`` drives
it through the influence vector ``r`` (``r_j = 1`` for a translation along the shaking,
0 for a DOF the shaking does not move, e.g. a rotation)::

    M y'' + C y' + K y = -M r a_i

and the force it puts back on floor ``i`` (the base shear, the reference of the interface
force) is a row of stiffness terms and a row of damping terms::

    R = s_k . y + s_c . y'

For the shear building's floors ``i+1..n`` (the worked example of docs/computational.md):
``M = diag(m_{i+1..n})``, ``K`` and ``C`` the tridiagonal chains of the story stiffnesses
and dashpots ``i+1..n``, ``r = 1`` and ``s_k = [k_{i+1}, 0, ..., 0]``,
``s_c = [c_{i+1}, 0, ..., 0]`` (story ``i+1``'s spring and dashpot).

The file
--------
NPZ (``numpy.savez``) with the arrays ``M``, ``C``, ``K`` (``nd x nd``) and ``influence``,
``shear_k``, ``shear_c`` (``nd``), in SI units (kg, N s/m, N/m; the rows in N/m and
N s/m). CSV: one row per line, ``key,v1,...,vnd``; a matrix key appears on ``nd``
consecutive lines (its rows in order), a vector key on one line; blank lines and lines
starting with ``#`` are skipped. Every key is required; another key is refused.

Checks (:func:`load_matrices`): every value finite; sizes agree; ``M`` symmetric and
positive definite; ``K`` symmetric and positive definite (floor ``i`` holds every DOF:
a DOF free to drift away from its base has no place in a substructure); ``C`` symmetric
and positive semi-definite. Symmetric means ``|A - A^T| <= 1e-9 max|A|``, loose enough for
matrices written in decimal with 10 significant digits and tight enough to refuse a
wrong entry. Errors (:class:`MatrixFileError`) name the file, the key and, in a CSV, the
line.

The entire-structure reference
------------------------------
:func:`assembled_entire` couples the experimental floors ``1..i`` (their ``M``, ``C``,
``K`` relative to the table) with the file's model in the coordinates ``q = [u_1..u_i,
y]``: floor ``i`` gets ``+R`` as an external force and the file's DOFs the load
``-M r (u_i'' + a_g)``. The coupled mass and stiffness matrices are not symmetric in these
coordinates, but the system is well defined and is exactly what the split with perfect
compatibility solves; for the shear building written as matrices it is the entire
building in other coordinates (the same Newmark result to round-off: tests). It is linear:
with yielding experimental stories the reference is not available.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg

MATRIX_KEYS = ("M", "C", "K")
VECTOR_KEYS = ("influence", "shear_k", "shear_c")
KEYS = MATRIX_KEYS + VECTOR_KEYS
SYMMETRY_RTOL = 1e-9


class MatrixFileError(ValueError):
    """A matrices file that cannot be used (the message names the file and the key)."""


@dataclass(frozen=True)
class MatrixModel:
    """A linear substructure on its base (module docstring): ``M, C, K`` (nd x nd) and the
    influence vector and base-shear rows (nd); ``source`` the file it came from."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    influence: np.ndarray
    shear_k: np.ndarray
    shear_c: np.ndarray
    source: str = ""

    @property
    def ndof(self) -> int:
        return self.M.shape[0]

    def frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies on a fixed base [Hz], ascending."""
        lam = scipy.linalg.eigh(self.K, self.M, eigvals_only=True)
        return np.sqrt(np.maximum(lam, 0.0)) / (2 * np.pi)

    def arrays(self) -> dict[str, np.ndarray]:
        return {key: getattr(self, key) for key in KEYS}


def from_substructure(sub) -> MatrixModel:
    """The matrices of a shear-building part (a
    :class:`~sstt_mj.structure.building.LinearSubstructure`, e.g. the computational floors
    of ``ShearBuilding.split``): ``r = 1``, the rows of its base story."""
    nd = sub.ndof
    shear_k, shear_c = np.zeros(nd), np.zeros(nd)
    shear_k[0], shear_c[0] = sub.base_story_stiffness, sub.base_story_damping
    return MatrixModel(np.array(sub.M, float), np.array(sub.C, float), np.array(sub.K, float),
                       np.ones(nd), shear_k, shear_c, "")


def write_matrices(path, model: MatrixModel) -> Path:
    """Write ``model`` as NPZ or CSV (by the suffix), atomically; CSV with 17 significant
    digits, so that it reads back exactly."""
    from sstt_mj.outputs.files import atomic_path

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".npz", ".csv"):
        raise MatrixFileError(f"{path}: a matrices file is .npz or .csv")
    with atomic_path(path) as tmp:
        if suffix == ".npz":
            with open(tmp, "wb") as fh:
                np.savez(fh, **model.arrays())
        else:
            lines = ["# sstt_mj computational substructure: key,values (SI units); "
                     "M, C, K one line per row"]
            for key in KEYS:
                A = np.atleast_2d(getattr(model, key))
                lines += [",".join([key] + [f"{v:.17g}" for v in row]) for row in A]
            tmp.write_text("\n".join(lines) + "\n")
    return path


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as data:
            return {key: np.array(data[key], dtype=float) for key in data.files}
    except (OSError, ValueError, TypeError) as exc:
        raise MatrixFileError(f"{path}: not a readable NPZ of numbers ({exc})") from None


def _read_csv(path: Path) -> tuple[dict[str, np.ndarray], dict[str, int]]:
    rows: dict[str, list] = {}
    first_line: dict[str, int] = {}
    last_key, width = None, None
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise MatrixFileError(f"{path}: cannot be read ({exc})") from None
    for lineno, fields in enumerate(csv.reader(text.splitlines()), start=1):
        if not fields or not "".join(fields).strip() or fields[0].lstrip().startswith("#"):
            continue
        key = fields[0].strip()
        where = f"{path}: line {lineno}"
        if key not in KEYS:
            raise MatrixFileError(f"{where}: unknown key {key!r} (known: {', '.join(KEYS)})")
        if key in rows and key != last_key:
            raise MatrixFileError(f"{where}: key {key!r} again, after other keys (a matrix's "
                                  "rows go on consecutive lines)")
        if key in rows and key in VECTOR_KEYS:
            raise MatrixFileError(f"{where}: key {key!r} is a vector: one line")
        try:
            values = [float(v) for v in fields[1:]]
        except ValueError as exc:
            raise MatrixFileError(f"{where}: key {key!r}: not a number ({exc})") from None
        if width is None:
            width = len(values)
        if len(values) != width or not values:
            raise MatrixFileError(f"{where}: key {key!r} has {len(values)} values, the lines "
                                  f"before {width} (one per DOF)")
        rows.setdefault(key, []).append(values)
        first_line.setdefault(key, lineno)
        last_key = key
    out = {key: np.array(v if key in MATRIX_KEYS else v[0], dtype=float)
           for key, v in rows.items()}
    return out, first_line


def load_matrices(path) -> MatrixModel:
    """Read and check a matrices file (module docstring); :class:`MatrixFileError` names
    the file, the key and (CSV) its line."""
    path = Path(path).expanduser()
    if not path.is_file():
        raise MatrixFileError(f"{path}: file not found")
    suffix = path.suffix.lower()
    lines: dict[str, int] = {}
    if suffix == ".npz":
        data = _read_npz(path)
    elif suffix == ".csv":
        data, lines = _read_csv(path)
    else:
        raise MatrixFileError(f"{path}: a matrices file is .npz or .csv, got {path.suffix!r}")

    def where(key):
        return f"{path}: key {key!r}" + (f" (line {lines[key]})" if key in lines else "")

    unknown = sorted(set(data) - set(KEYS))
    if unknown:
        raise MatrixFileError(f"{path}: unknown key(s) {', '.join(map(repr, unknown))} "
                              f"(known: {', '.join(KEYS)})")
    missing = [key for key in KEYS if key not in data]
    if missing:
        raise MatrixFileError(f"{path}: missing key(s) {', '.join(map(repr, missing))} "
                              f"(needs {', '.join(KEYS)})")
    M = data["M"]
    if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] < 1:
        raise MatrixFileError(f"{where('M')}: must be a square matrix, got shape {M.shape}")
    nd = M.shape[0]
    for key in KEYS:
        A = data[key]
        shape = (nd, nd) if key in MATRIX_KEYS else (nd,)
        if A.shape != shape:
            raise MatrixFileError(f"{where(key)}: shape {A.shape}, needs {shape} "
                                  f"(M has {nd} DOFs)")
        bad = np.argwhere(~np.isfinite(A))
        if len(bad):
            raise MatrixFileError(f"{where(key)}: entry {tuple(int(x) for x in bad[0])} is "
                                  f"not finite ({A[tuple(bad[0])]!r})")
    for key, definite in (("M", True), ("K", True), ("C", False)):
        A = data[key]
        scale = float(np.max(np.abs(A))) if A.size else 0.0
        asym = float(np.max(np.abs(A - A.T)))
        if asym > SYMMETRY_RTOL * scale:
            j, k = np.unravel_index(int(np.argmax(np.abs(A - A.T))), A.shape)
            raise MatrixFileError(f"{where(key)}: not symmetric ({key}[{j},{k}] = "
                                  f"{A[j, k]:.6g}, {key}[{k},{j}] = {A[k, j]:.6g})")
        lam = np.linalg.eigvalsh(0.5 * (A + A.T))
        if definite and not lam[0] > 1e-12 * max(scale, 1e-300):
            what = ("every DOF needs mass" if key == "M" else
                    "floor i must hold every DOF (no free drift relative to the base)")
            raise MatrixFileError(f"{where(key)}: not positive definite (smallest eigenvalue "
                                  f"{lam[0]:.6g}; {what})")
        if not definite and lam[0] < -1e-9 * scale:
            raise MatrixFileError(f"{where(key)}: not positive semi-definite (eigenvalue "
                                  f"{lam[0]:.6g}: a damper that feeds energy in)")
    return MatrixModel(M, data["C"], data["K"], data["influence"], data["shear_k"],
                       data["shear_c"], str(path))


def check_stability(model: MatrixModel, dt: float, gamma: float, beta: float,
                    where: str = "") -> None:
    """Refuse a model with a mode conditionally stable Newmark cannot integrate at ``dt``
    (``omega dt <= 1 / sqrt(gamma/2 - beta)``, ``dt <= 0.551 T`` for beta = 1/6), naming the
    mode; MatrixFileError. Average acceleration (beta = 1/4) has no limit."""
    from sstt_mj.structure.newmark import stability_limit

    limit = stability_limit(gamma, beta)
    if not np.isfinite(limit):
        return
    f = model.frequencies_hz()
    w = 2 * np.pi * f
    if w[-1] * dt > limit:
        first = int(np.argmax(w * dt > limit)) + 1
        also = f" (modes {first}-{len(f)} exceed the limit)" if first < len(f) else ""
        raise MatrixFileError(
            f"{where or model.source}: mode {len(f)} of the matrices ({f[-1]:.6g} Hz, period "
            f"{1e3 / f[-1]:.4g} ms) has omega dt = {w[-1] * dt:.4g} > {limit:.4g}{also}: "
            f"Newmark with gamma {gamma:g}, beta {beta:.4g} is stable only for dt <= "
            f"{limit / (2 * np.pi):.3f} of the shortest period. Shorten integration.dt_s to "
            f"<= {limit / w[-1] * 1e3:.4g} ms or set integration.beta = 0.25 (average "
            "acceleration, unconditionally stable).")


def assembled_entire(exp_sub, model: MatrixModel):
    """``(M, C, K, loads)`` of the experimental floors coupled with ``model`` in the
    coordinates ``q = [u_1..u_i, y]`` (module docstring); ``loads`` is the ground
    acceleration's load vector."""
    ne, nd = exp_sub.ndof, model.ndof
    n = ne + nd
    M, C, K = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    e, c = slice(0, ne), slice(ne, n)
    M[e, e], C[e, e], K[e, e] = exp_sub.M, exp_sub.C, exp_sub.K
    M[c, c], C[c, c], K[c, c] = model.M, model.C, model.K
    # floor i: m_i a_i + (restoring) - R = -m_i a_g, R = s_k y + s_c y'
    K[ne - 1, c] -= model.shear_k
    C[ne - 1, c] -= model.shear_c
    # the file's DOFs: M (y'' + r u_i'') + C y' + K y = -M r a_g
    Mr = model.M @ model.influence
    M[c, ne - 1] += Mr
    loads = -np.concatenate([exp_sub.M @ np.ones(ne), Mr])
    return M, C, K, loads


def assembled_frequencies_hz(exp_sub, model: MatrixModel) -> np.ndarray:
    """Undamped frequencies of the assembled structure [Hz], ascending (the real parts of
    the non-symmetric eigenproblem's roots)."""
    M, _, K, _ = assembled_entire(exp_sub, model)
    lam = scipy.linalg.eigvals(K, M)
    return np.sort(np.sqrt(np.maximum(lam.real, 0.0))) / (2 * np.pi)


def assembled_entire_response(exp_sub, model: MatrixModel, ground_accel, dt: float,
                              gamma: float = 0.5, beta: float = 1 / 6):
    """The entire-structure reference of a matrix substructure, as an
    :class:`~sstt_mj.structure.entire.EntireResponse`: the experimental floors relative to
    the table, the file's DOF ``j`` as ``u_i + y_j`` (how the coupling loop records it: the
    DOF's displacement relative to the table when ``r_j = 1``), ``a_abs`` the absolute
    accelerations ``a_i + y_j''`` likewise; ``story_shear`` holds the experimental stories'
    forces and then ``R`` (the file's base shear) in the column of the first file DOF, the
    other file columns NaN (a matrix model has no stories)."""
    from sstt_mj.structure.entire import EntireResponse
    from sstt_mj.structure.newmark import Newmark

    ag = np.asarray(ground_accel, dtype=float)
    M, C, K, loads = assembled_entire(exp_sub, model)
    states = Newmark(M, C, K, loads, dt, gamma, beta).run(ag)
    ne, nd = exp_sub.ndof, model.ndof
    n = ne + nd
    q, qd, qa = states[:, :n], states[:, n:2 * n], states[:, 2 * n:]
    u, v, a = q.copy(), qd.copy(), qa + ag[:, None]
    u[:, ne:] += q[:, ne - 1: ne]
    v[:, ne:] += qd[:, ne - 1: ne]
    a[:, ne:] = qa[:, ne:] + a[:, ne - 1: ne]
    k = np.asarray(exp_sub.story_stiffnesses, dtype=float)
    dash = _chain_dashpots(exp_sub)
    shear = np.full((len(ag), n), np.nan)
    if len(k) == ne and dash is not None:   # story forces of a shear chain
        shear[:, :ne] = (k * np.diff(q[:, :ne], axis=1, prepend=0.0)
                         + dash * np.diff(qd[:, :ne], axis=1, prepend=0.0))
    shear[:, ne] = q[:, ne:] @ model.shear_k + qd[:, ne:] @ model.shear_c
    return EntireResponse(np.arange(len(ag)) * dt, u, v, a, shear)


def _chain_dashpots(sub):
    """The story dashpots of a shear-chain part when its ``C`` is a chain (else None)."""
    C = np.asarray(sub.C)
    nd = C.shape[0]
    c = np.array([-C[j, j - 1] if j else 0.0 for j in range(nd)])
    c[0] = C[0, 0] - (c[1] if nd > 1 else 0.0)
    from sstt_mj.structure.building import _chain_stiffness

    return c if np.allclose(_chain_stiffness(c), C, rtol=1e-12, atol=0) else None
