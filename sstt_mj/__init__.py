"""sstt_mj: a virtual lab for substructure shake table tests with inertial force control.

The public Python API is what ``import sstt_mj`` offers (``docs/api.md``); every name but
``G`` and ``__version__`` is imported when first used, so ``import sstt_mj`` stays light.

A run in five lines::

    import sstt_mj
    cfg = sstt_mj.RunConfig().replace(motion={"duration_s": 5})
    result = sstt_mj.run(cfg)
    print(sstt_mj.summary_table(result.summary))
    sstt_mj.write_run(result, "runs/api_demo", recording=False)

A controller of your own (``step(reference, measurement) -> command`` at the force loop's
rate, ``reset()`` before the run) in place of Eqn 3.2: ``sstt_mj.run(cfg,
controller=MyController())``.

Names
-----
``RunConfig``, ``ConfigError``
    The validated configuration (:mod:`sstt_mj.config`); ``RunConfig.load(path)``,
    ``cfg.replace(section={key: value})``, ``cfg.save(path)``.
``run(config=None, *, controller=None, progress=None, keep_unstable=True)``
    The substructured test beside the entire-structure reference: a ``RunResult``
    (``config``, ``motion``, ``entire``, ``histories``, ``summary``).
``write_run(result, folder, recording=True)``
    The run folder of ``sstt run`` (:mod:`sstt_mj.outputs.run_folder`).
``summary_table(summary)``
    The summary as ``sstt run`` prints it.
``make_plan(config, margin=0.1, progress=None)``, ``write_plan(plan, folder)``, ``plan_text(plan)``
    The feasibility plan of ``sstt plan`` (:mod:`sstt_mj.plan`).
``record_identification_test(path, ...)``
    A virtual white-noise identification test written as the CSV ``sstt identify --file``
    reads.
``load_plant(path)``, ``load_controller(path, rate_hz=None)``
    A plant file (``plant_fit.json`` of ``sstt identify``) and a controller file, checked.
``paper_case``
    Every number of the paper (:mod:`sstt_mj.paper_case`).
"""

from __future__ import annotations

__version__ = "0.1.0"

from sstt_mj.units import G  # noqa: F401  (standard gravity, m/s^2)

_LAZY = {
    "RunConfig": ("sstt_mj.config", "RunConfig"),
    "ConfigError": ("sstt_mj.config", "ConfigError"),
    "RunResult": ("sstt_mj.assemble", "RunResult"),
    "write_run": ("sstt_mj.outputs.run_folder", "write_run"),
    "summary_table": ("sstt_mj.outputs.summary", "summary_table"),
    "make_plan": ("sstt_mj.plan", "make_plan"),
    "write_plan": ("sstt_mj.plan", "write_plan"),
    "plan_text": ("sstt_mj.plan", "plan_text"),
    "Plan": ("sstt_mj.plan", "Plan"),
    "load_plant": ("controllers.plant_file", "load_plant"),
    "load_controller": ("controllers.controller_file", "load_controller"),
}
"""Public name -> (module, attribute), imported on first use (:func:`__getattr__`)."""

__all__ = ["G", "__version__", "run", "record_identification_test", "paper_case",
           *_LAZY]


def __getattr__(name: str):
    """The lazily imported names of :data:`_LAZY` (and the ``paper_case`` module)."""
    import importlib

    if name == "paper_case":
        return importlib.import_module("sstt_mj.paper_case")
    if name not in _LAZY:
        raise AttributeError(f"module 'sstt_mj' has no attribute {name!r}")
    module, attribute = _LAZY[name]
    return getattr(importlib.import_module(module), attribute)


def __dir__():
    return sorted(set(globals()) | set(__all__))


def run(config=None, *, controller=None, progress=None, keep_unstable: bool = True):
    """Run the test of ``config`` (default: the paper case on the embedded motion).

    ``controller``: an object with ``step(reference, measurement) -> command`` (force
    reference and load cell [N] to valve command [V], once per physics sample at
    ``integration.substeps / integration.dt_s``) and optionally ``reset()``, run in place
    of the configured force controller. ``progress(steps_done)`` is called every 1000
    structural steps. With ``keep_unstable`` (the default) a run that diverges returns what
    was recorded, ``result.summary["status"] == "unstable"``; else it raises
    :class:`~sstt_mj.coupling.loop.UnstableRunError`. Returns a
    :class:`~sstt_mj.assemble.RunResult`.
    """
    from sstt_mj import assemble
    from sstt_mj.config import RunConfig

    cfg = RunConfig() if config is None else config
    return assemble.run(cfg, progress=progress, keep_unstable=keep_unstable,
                        controller=controller)


def record_identification_test(path, duration_s: float = 20.0, rate_hz: float = 4000.0,
                               rms_v: float = 1.0, seed: int = 0):
    """Drive the virtual fixed-base actuator (Eqn 3.1) with band-limited white noise and
    write the valve command and the load cell as CSV (columns ``command,force``), as a
    real rig's DAQ would record them for ``sstt identify --file PATH --rate RATE``.
    Returns the path."""
    from pathlib import Path

    import numpy as np

    from controllers.identification import white_noise_test
    from sstt_mj.lab.identification import virtual_actuator
    from sstt_mj.outputs.files import atomic_path

    x, y = white_noise_test(virtual_actuator(rate_hz), duration_s, rate_hz, rms_v=rms_v,
                            seed=seed)
    path = Path(path)
    with atomic_path(path) as tmp:
        np.savetxt(tmp, np.column_stack([x, y]), delimiter=",", header="command,force",
                   comments="", fmt="%.10g")
    return path
