"""An actuator's plant (valve command [V] to force [N]) read from a file.

Three formats, told apart by their keys:

``plant_fit.json`` of ``sstt identify``
    Its continuous transfer function ``num``/``den`` (the other keys are the fit's report
    and are not read).
a plain transfer function ``{"num": [...], "den": [...]}``
    Continuous, coefficients highest power first (the same two keys).
the balanced state space ``plant_ss.json`` of ``sstt identify``
    ``A``, ``B``, ``C``, ``D`` discretised with a zero-order hold at ``rate_hz`` (the
    controller-file format ``sstt_mj.state_space/1``). It is **converted** to the continuous
    plant by the exact inverse of the ZOH, ``[[Ac, Bc], [0, 0]] = logm([[A, B], [0, I]]) *
    rate_hz``, so it can be used at any physics rate: re-discretised with the ZOH at its own
    rate it gives back the file's system (to rounding). A discrete pole on the negative real
    axis has no continuous equivalent and is refused.

Every plant is checked: finite coefficients, strictly proper (the actuator model has no
direct feedthrough: the force cannot respond within the sample of the command), and stable,
every pole with a negative real part. A pole at the origin (an integrator) is refused as
well: valve command to force against a specimen has a finite static gain (Eqn 3.1 has
one), so an integrator in an identified force plant is a fitting artefact, and a marginally
stable plant would let an offset in the valve command drift the force without bound in the
open-loop checks. Errors are :class:`PlantFileError`, naming the file and the field.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import control as ct
import numpy as np

from controllers.models import plant_tf

STATE_SPACE_FORMAT = "sstt_mj.state_space/1"


class PlantFileError(ValueError):
    """A plant file that is missing, malformed or holds an unusable plant."""


def _coefficients(path, data, key) -> list[float]:
    c = data[key]
    if not isinstance(c, list) or not c:
        raise PlantFileError(f"{path}: '{key}' must be a non-empty list of numbers, got {c!r}")
    for j, v in enumerate(c):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise PlantFileError(f"{path}: '{key}'[{j}] must be a number, got {v!r}")
        if not math.isfinite(v):
            raise PlantFileError(f"{path}: '{key}'[{j}] must be finite, got {v!r}")
    return [float(v) for v in c]


def _matrix(path, data, key, shape) -> np.ndarray:
    try:
        m = np.array(data[key], dtype=np.float64)
    except (TypeError, ValueError):
        raise PlantFileError(f"{path}: '{key}' must be numbers, got {data[key]!r}") from None
    if m.size != int(np.prod(shape)):
        raise PlantFileError(f"{path}: '{key}' must have shape {shape}, got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise PlantFileError(f"{path}: '{key}' must be finite")
    return m.reshape(shape)


def _check_poles(path, poles, field) -> None:
    poles = np.asarray(poles, dtype=complex)
    if np.any(poles == 0):
        raise PlantFileError(
            f"{path}: '{field}': a pole at the origin (an integrator); a force plant against "
            "a specimen has a finite static gain, so it is refused")
    bad = poles[np.real(poles) >= 0]
    if bad.size:
        raise PlantFileError(
            f"{path}: '{field}': unstable plant, pole(s) "
            f"{', '.join(f'{p:.4g}' for p in bad)} not in the left half plane")


def _transfer_function(path, data):
    num, den = _coefficients(path, data, "num"), _coefficients(path, data, "den")
    if den[0] == 0.0:
        raise PlantFileError(f"{path}: 'den': the leading coefficient must not be 0")
    if not any(num):
        raise PlantFileError(f"{path}: 'num': all coefficients are 0 (no plant)")
    order_num = len(num) - next(i for i, v in enumerate(num) if v != 0.0) - 1
    order_den = len(den) - 1
    if order_num > order_den:
        raise PlantFileError(f"{path}: 'num': improper transfer function (numerator order "
                             f"{order_num} > denominator order {order_den})")
    if order_num == order_den:
        raise PlantFileError(f"{path}: 'num': the plant must be strictly proper (numerator "
                             f"order {order_num} = denominator order {order_den}: a direct "
                             "feedthrough from valve command to force)")
    _check_poles(path, np.roots(den), "den")
    return plant_tf(num, den)


def _state_space(path, data):
    for key in ("A", "B", "C", "D", "rate_hz"):
        if key not in data:
            raise PlantFileError(f"{path}: missing key '{key}' of a state-space plant file")
    rate = data["rate_hz"]
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) \
            or not math.isfinite(rate) or rate <= 0:
        raise PlantFileError(f"{path}: 'rate_hz' must be a finite number > 0, got {rate!r}")
    A = np.array(data["A"], dtype=object)
    n = A.shape[0] if A.ndim >= 1 else 0
    if n == 0:
        raise PlantFileError(f"{path}: 'A' must be a non-empty square matrix")
    A = _matrix(path, data, "A", (n, n))
    B = _matrix(path, data, "B", (n, 1))
    C = _matrix(path, data, "C", (1, n))
    D = _matrix(path, data, "D", (1, 1))
    if D[0, 0] != 0.0:
        raise PlantFileError(f"{path}: 'D': the plant must be strictly proper, got "
                             f"D = {D[0, 0]:g} (a direct feedthrough from command to force)")
    zpoles = np.linalg.eigvals(A)
    if np.any(np.abs(zpoles) >= 1):
        bad = zpoles[np.abs(zpoles) >= 1]
        raise PlantFileError(f"{path}: 'A': unstable plant, discrete pole(s) "
                             f"{', '.join(f'{p:.6g}' for p in bad)} not inside the unit circle")
    if np.any((np.abs(np.imag(zpoles)) <= 1e-12) & (np.real(zpoles) <= 0)):
        raise PlantFileError(f"{path}: 'A': a discrete pole on the non-positive real axis has "
                             "no continuous equivalent under the zero-order hold")
    from scipy.linalg import logm

    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n:] = A, B
    M[n, n] = 1.0
    L = logm(M) * float(rate)
    if np.max(np.abs(np.imag(L))) > 1e-9 * max(1.0, np.max(np.abs(L))):
        raise PlantFileError(f"{path}: 'A': no real continuous equivalent under the ZOH")
    L = np.real(L)
    sys = ct.ss(L[:n, :n], L[:n, n:], C, D, name="H_fc", inputs="valve", outputs="force")
    _check_poles(path, np.linalg.eigvals(L[:n, :n]), "A")
    return sys


def load_plant(path):
    """The continuous plant (python-control LTI, valve command to force) of a plant file:
    a transfer function for ``num``/``den`` files, a state space for ``plant_ss.json``
    (converted from its ZOH discretisation). :class:`PlantFileError` names the file and
    the field when it cannot be used."""
    path = Path(path).expanduser()
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise PlantFileError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PlantFileError(f"{path}: cannot be read ({exc})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlantFileError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise PlantFileError(f"{path}: expected a JSON object, got {type(data).__name__}")
    if "A" in data or data.get("format") == STATE_SPACE_FORMAT:
        return _state_space(path, data)
    for key in ("num", "den"):
        if key not in data:
            raise PlantFileError(
                f"{path}: no transfer function (missing key '{key}'): expected "
                "{\"num\": [...], \"den\": [...]} (the plant_fit.json of sstt identify) or a "
                "state space "
                "{\"A\", \"B\", \"C\", \"D\", \"rate_hz\"} (its plant_ss.json)")
    return _transfer_function(path, data)
