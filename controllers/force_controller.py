"""The force controller that runs at the physics rate, here and on a real rig.

:class:`ForceController` wraps a discrete :class:`~controllers.realization.StateSpaceFilter`
(reference and measured force in, valve command out), with a command clamp and a plain
JSON file that the hardware bridge and the C export load. :class:`PassThrough` is the
ideal interface's "controller": the command is the reference.
"""

from __future__ import annotations

import json
from pathlib import Path

from .realization import StateSpaceFilter

FILE_FORMAT = "sstt_mj.state_space/1"
"""The format tag of a controller file."""


class ForceController:
    """Error-driven force controller: ``command = H_C(reference - measurement)``.

    Parameters
    ----------
    filt : StateSpaceFilter
        The discretised controller.
    command_limit : float or None
        Symmetric clamp on the valve command [V]; ``None`` for none. Saturated samples are
        counted in ``saturated_samples``.
    name : str
        What the controller is (kept in saved files and reports).
    """

    def __init__(self, filt: StateSpaceFilter, command_limit: float | None = None,
                 name: str = "controller"):
        if command_limit is not None and not command_limit > 0:
            raise ValueError(f"command_limit must be > 0 or None, got {command_limit!r}")
        self.filt, self.command_limit, self.name = filt, command_limit, name
        self.saturated_samples = 0

    @property
    def rate_hz(self) -> float:
        return self.filt.rate_hz

    def reset(self) -> None:
        self.filt.reset()
        self.saturated_samples = 0

    def step(self, reference: float, measurement: float) -> float:
        u = self.filt.step(reference - measurement)
        lim = self.command_limit
        if lim is not None and (u > lim or u < -lim):
            self.saturated_samples += 1
            u = lim if u > 0 else -lim
        return u

    def save(self, path) -> Path:
        """Write the controller as a plain JSON file that :meth:`load` reads back exactly
        (atomically: a temporary file beside it, then renamed)."""
        import os

        path = Path(path)
        data = {"format": FILE_FORMAT, "name": self.name,
                "command_limit": self.command_limit, **self.filt.to_dict()}
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            tmp.write_text(json.dumps(data, indent=1))
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        return path

    @classmethod
    def load(cls, path, rate_hz: float | None = None) -> "ForceController":
        """The controller of a controller file, checked
        (:func:`controllers.controller_file.load_controller`: JSON or TOML, state space or
        transfer function; with ``rate_hz`` a file made for another rate is refused).
        Raises :class:`~controllers.controller_file.ControllerFileError` (a ValueError)
        naming the file and the field."""
        from .controller_file import load_controller

        return load_controller(path, rate_hz)


class PassThrough:
    """The ideal interface: the command is the reference force itself (no loop, no lag)."""

    name = "ideal"
    saturated_samples = 0

    def reset(self) -> None:
        pass

    def step(self, reference: float, measurement: float) -> float:
        return reference
