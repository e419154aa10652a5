"""Per-step cost of OpenSees as the computational engine beside the built-in Newmark.

    .venv/bin/python bench/bench_opensees.py [--steps N] [--repeat R]

For the paper's computational floors (3-6, linear) and the same floors with a Bouc-Wen
story 3 (yield drift 0.8 mm, n = 2), prints the microseconds per structural step of
``ComputationalSubstructure.step`` (the built-in: one matrix product, or Newton on the
Bouc-Wen story) and of ``OpenSeesSubstructure.step`` (a new UniformExcitation, one
``analyze``, the reactions and the recorded nodes read back), best of ``--repeat`` runs of
``--steps`` steps under a 2.3 Hz separation acceleration of 3 m/s^2, side by side with
the ratio. Needs OpenSeesPy (``pip install 'sstt-mj[opensees]'``).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from sstt_mj.computational import ComputationalSubstructure
from sstt_mj.structure.bouc_wen import BoucWen
from sstt_mj.structure.building import ShearBuilding
from sstt_mj.structure.opensees_backend import OpenSeesSubstructure, chain_builder

SPLIT = 2
DT = 1e-3


def cases() -> dict[str, ShearBuilding]:
    linear = ShearBuilding()
    yielding = ShearBuilding(yielding=(None, None, BoucWen(0.0008, 0.1, 2.0), None, None,
                                       None))
    return {"linear": linear, "Bouc-Wen story 3": yielding}


def best_us(make, accel: np.ndarray, repeat: int) -> float:
    """Best microseconds per ``step`` over ``repeat`` runs from rest of a fresh model."""
    best = math.inf
    for _ in range(repeat):
        model = make()
        model.reset(accel[0])
        step = model.step
        t0 = time.perf_counter()
        for a in accel[1:]:
            step(a)
        best = min(best, (time.perf_counter() - t0) / (len(accel) - 1) * 1e6)
        if hasattr(model, "close"):
            model.close()
    return best


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=5000)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args(argv)
    t = np.arange(a.steps + 1) * DT
    accel = 3.0 * np.sin(2 * np.pi * 2.3 * t)
    print(f"{'case':18s} {'built-in us/step':>17s} {'OpenSees us/step':>17s} {'ratio':>7s}")
    for name, building in cases().items():
        _, comp = building.split(SPLIT)
        floors = comp.floors
        builtin = best_us(lambda: ComputationalSubstructure(comp, DT), accel, a.repeat)
        opensees = best_us(lambda: OpenSeesSubstructure(
            chain_builder(building, floors), 0, list(range(1, len(floors) + 1)), 1, DT,
            floors=floors), accel, a.repeat)
        print(f"{name:18s} {builtin:17.2f} {opensees:17.2f} {opensees / builtin:7.1f}")


if __name__ == "__main__":
    main()
