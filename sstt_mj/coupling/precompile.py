"""Fill numba's on-disk cache with every compiled kernel of sstt_mj, in one process.

Usage: ``python -m sstt_mj.coupling.precompile``

The compiled force loop (:mod:`sstt_mj.coupling.compiled`) and the compiled Bouc-Wen story
(:mod:`sstt_mj.structure.bouc_wen_compiled`) are compiled by numba the first time a process
needs them and kept in ``__pycache__`` beside their sources (``cache=True``); every later
process loads them. On a fresh clone, several processes that start together (the test
suite's workers, the sweep's pool) each compile the same kernels before any of them has
written the cache: about 7 s of CPU each. This command compiles them once, by running a few
very short cases that take every compiled path: the twin, the MuJoCo rig, a yielding
building on each integration of its hysteretic variable. With a filled cache it only loads
them (about a second).

``make test`` starts it (``tests/conftest.py``) beside pytest's workers while they collect
the tests, and the workers wait for it before the first test; a lab can run it once after
installing, so that the first ``sstt run`` does not compile.
"""

from __future__ import annotations

import sys
import time

DURATION_S = 0.02
"""Simulated time of each case [s]: a few structural steps reach every kernel."""


def cases():
    """``(name, RunConfig)`` of the runs that take every compiled path."""
    from sstt_mj.config import RunConfig

    base = RunConfig().replace(motion={"duration_s": DURATION_S})
    yielding = {"yield_drift_m": [0.003, 0, 0.002, 0, 0, 0],
                "post_yield_ratio": [0.1] * 6}
    return (
        ("twin", base),
        ("mujoco", base.replace(rig={"kind": "mujoco"})),
        ("yielding twin, backward Euler", base.replace(structure=yielding)),
        ("yielding twin, trapezoidal",
         base.replace(structure={**yielding, "bouc_wen_integration": "trapezoidal"})),
    )


def precompile(log=print) -> float:
    """Run :func:`cases` (compiling what the cache lacks); the seconds it took."""
    from sstt_mj import assemble

    t0 = time.perf_counter()
    for name, cfg in cases():
        t = time.perf_counter()
        assemble.run(cfg)
        log(f"sstt precompile: {name}: {time.perf_counter() - t:.1f} s")
    return time.perf_counter() - t0


def main() -> int:
    print(f"sstt precompile: done in {precompile():.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
