"""Controllers written by hand for tests/test_controller_file.py (not a test module).

``PI`` is a plain proportional-integral force controller, ``u = kp e + ki x`` with the
forward-Euler integrator ``x += e / rate_hz`` and ``e = reference - measurement``, written
out in Python, independently of ``controllers.realization``; its ``to_lti()`` is the same
law as a discrete state space (``A = 1, B = 1/rate, C = ki, D = kp``).
"""

import control as ct


class PI:
    def __init__(self, kp: float, ki: float, rate_hz: float = 4000.0):
        self.kp, self.ki, self.rate_hz = float(kp), float(ki), float(rate_hz)
        self.name = f"hand-written PI (kp {kp:g} V/N, ki {ki:g} V/(N s))"
        self.x = 0.0

    def reset(self) -> None:
        self.x = 0.0

    def step(self, reference: float, measurement: float) -> float:
        e = reference - measurement
        u = self.ki * self.x + self.kp * e
        self.x = self.x + (1.0 / self.rate_hz) * e
        return u

    def to_lti(self):
        return ct.ss([[1.0]], [[1.0 / self.rate_hz]], [[self.ki]], [[self.kp]],
                     1.0 / self.rate_hz)

    def file_data(self) -> dict:
        """The same controller as a state-space controller file."""
        return {"format": "sstt_mj.state_space/1", "name": self.name,
                "A": [[1.0]], "B": [1.0 / self.rate_hz], "C": [self.ki], "D": self.kp,
                "rate_hz": self.rate_hz}


class PIWithoutLTI(PI):
    """The same PI without ``to_lti`` (only ``step`` and ``reset``)."""

    to_lti = None


class NoStep:
    """Not a controller: no ``step``."""

    def reset(self) -> None:
        pass
