"""The perturbed-plant sweep's wall time before and after the compiled force loop.

Usage: python bench/bench_sweep_compiled.py [SPEC] [--workers N] [--draws N]

Runs the sweep SPEC (default ``examples/sweep_perturbed_hydraulic.toml``: 20 perturbed
hydraulic actuators x 4 compensators = 80 runs of Chi-Chi TCU068-E at 0.5 g on the MuJoCo
rig, the record read from ``../shared`` beside the checkout) twice into fresh folders, side
by side in this process: "before" with ``SSTT_PYTHON_LOOP=1`` (the force loop in Python,
as every run was before the compiled loop) and "after" with the compiled loop, on the same
number of local workers. Prints both wall times, their ratio, and checks that the two
results tables agree to the bit in every metric (the compiled loop reproduces the Python
one). ``--draws N`` runs only the first N draws (a quicker look; the README's figure is the
whole spec).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sstt_mj.coupling.compiled import ENV_PYTHON_LOOP  # noqa: E402
from sstt_mj.sweep.runner import run_sweep  # noqa: E402

SPEC = ROOT / "examples" / "sweep_perturbed_hydraulic.toml"


def _spec_with_draws(spec: Path, draws: int | None, tmp: Path) -> Path:
    """``spec`` itself, or a copy beside it whose ``[sample] draws`` is ``draws``."""
    if draws is None:
        return spec
    text, n = re.subn(r"(?m)^draws\s*=\s*\d+", f"draws = {int(draws)}", spec.read_text())
    if n != 1:
        raise SystemExit(f"bench_sweep_compiled: {spec}: no single 'draws = N' line to change")
    copy = spec.with_name(f".bench_{spec.stem}_{os.getpid()}.toml")   # relative paths hold
    copy.write_text(text)
    return copy


def sweep_times(spec: Path, workers: int, draws: int | None = None) -> dict:
    """Wall times [s] of the sweep with the Python and the compiled loop, its runs, and
    the largest difference between the two results tables' metrics."""
    out = {}
    tables = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = _spec_with_draws(spec, draws, Path(tmp))
        try:
            for name, python in (("before", True), ("after", False)):
                if python:
                    os.environ[ENV_PYTHON_LOOP] = "1"   # inherited by the pool's workers
                else:
                    os.environ.pop(ENV_PYTHON_LOOP, None)
                t0 = time.perf_counter()
                rep = run_sweep(path, Path(tmp) / name, workers=workers, progress=False,
                                log=lambda *_: None)
                out[name] = time.perf_counter() - t0
                out["runs"] = rep.ran
                tables[name] = pd.read_parquet(rep.results).sort_values("point_id")
        finally:
            os.environ.pop(ENV_PYTHON_LOOP, None)
            if path != spec:
                path.unlink(missing_ok=True)
    a, b = tables["before"], tables["after"]
    # every column but the timings: parameters, status, reasons and metrics
    metrics = [c for c in a.columns if c not in ("wall_time_s", "attempts")]
    numeric = [c for c in metrics if pd.api.types.is_numeric_dtype(a[c])]
    out["metrics"] = metrics
    out["identical"] = all(np.array_equal(a[c].to_numpy(), b[c].to_numpy(), equal_nan=True)
                           for c in numeric)
    out["status_equal"] = all(list(a[c]) == list(b[c]) for c in metrics if c not in numeric)
    return out


def report(r: dict, spec: Path, workers: int) -> str:
    return "\n".join([
        f"sweep {spec.name}: {r['runs']} runs on {workers} local worker(s)",
        f"  before (force loop in Python, {ENV_PYTHON_LOOP}=1): {r['before']:7.1f} s wall",
        f"  after (compiled force loop):                 {r['after']:7.1f} s wall",
        f"  after / before {r['after'] / r['before']:.3f} (x{r['before'] / r['after']:.1f} "
        f"faster); results identical in {len(r['metrics'])} metric columns: "
        f"{'yes' if r['identical'] and r['status_equal'] else 'NO'}"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec", nargs="?", default=str(SPEC))
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--draws", type=int, default=None)
    a = ap.parse_args()
    spec = Path(a.spec).resolve()
    r = sweep_times(spec, a.workers, a.draws)
    print(report(r, spec, a.workers))
    if not (r["identical"] and r["status_equal"]):
        sys.exit(1)


if __name__ == "__main__":
    main()
