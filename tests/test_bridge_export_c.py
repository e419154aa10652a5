"""The controller exported as C99 computes what the Python ForceController computes.

The paper's controller (Eqn 3.2, corrected reading, Tustin at 4 kHz, balanced) is exported,
compiled with gcc into a small driver that reads a random (reference, measurement) signal
from stdin and prints every command with %.17g. Tolerance: 1e-12 of the command's peak (the
same operations in the same order; only summation details of numpy's dot may differ, at
~1e-16).
"""

import shutil
import subprocess

import numpy as np
import pytest

from controllers.force_controller import ForceController
from hardware_bridge.export_c import export
from hardware_bridge.target import build_parts
from sstt_mj.config import RunConfig

DRIVER = """\
/* driver: reads "N" then N lines "reference measurement", prints each command %.17g */
#include <stdio.h>
#include "{prefix}.h"

int main(void)
{{
    {prefix}_t c;
    long n, k;
    double r, m;
    {prefix}_init(&c);
    if (scanf("%ld", &n) != 1)
        return 2;
    for (k = 0; k < n; ++k) {{
        if (scanf("%lf %lf", &r, &m) != 2)
            return 3;
        printf("%.17g\\n", {prefix}_step(&c, r, m));
    }}
    printf("saturated %lu\\n", c.saturated);
    return 0;
}}
"""


def write_driver(out_dir, prefix: str):
    """A small ``main`` that runs the exported controller on stdin."""
    path = out_dir / f"{prefix}_driver.c"
    path.write_text(DRIVER.format(prefix=prefix))
    return path


GCC = shutil.which("gcc")
pytestmark = pytest.mark.skipif(GCC is None, reason="gcc not on this machine")


def _compile(tmp_path, ctrl, prefix):
    paths = export(ctrl, tmp_path, prefix, unclamped=ctrl.command_limit is None)
    driver = write_driver(tmp_path, prefix)
    exe = tmp_path / prefix
    subprocess.run([GCC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic",
                    "-ffp-contract=off", "-o", str(exe), str(driver), str(paths["source"])],
                   check=True, capture_output=True, text=True)
    return exe, paths


def _python(ctrl, r, m):
    ctrl.reset()
    out = np.array([ctrl.step(a, b) for a, b in zip(r, m)])
    return out, ctrl.saturated_samples


def _c(exe, r, m):
    text = f"{len(r)}\n" + "".join(f"{float(a)!r} {float(b)!r}\n" for a, b in zip(r, m))
    res = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True,
                         timeout=30)
    lines = res.stdout.split("\n")
    return np.array([float(x) for x in lines[:len(r)]]), int(lines[len(r)].split()[1])


@pytest.mark.parametrize("limit", [None, 5.0])
def test_exported_c_matches_the_python_controller(tmp_path, limit):
    ctrl = build_parts(RunConfig(), "twin")[1]
    ctrl = ForceController(ctrl.filt, limit, ctrl.name)
    exe, paths = _compile(tmp_path, ctrl, "paper_ctrl")
    rng = np.random.default_rng(42)
    n = 4000                                          # 1 s at 4 kHz
    r = 300.0 * rng.standard_normal(n)
    m = 300.0 * rng.standard_normal(n)
    y_py, sat_py = _python(ctrl, r, m)
    y_c, sat_c = _c(exe, r, m)
    peak = np.max(np.abs(y_py))
    err = np.max(np.abs(y_c - y_py)) / peak
    print(f"C vs Python, limit {limit}: max |diff| / peak = {err:.2e} (peak {peak:.4g} V)")
    assert err <= 1e-12
    assert sat_c == sat_py and (sat_py > 0) == (limit is not None)
    # the plain controller file beside the C reads back the same controller
    again = ForceController.load(paths["json"])
    assert np.array_equal(again.filt.A, ctrl.filt.A) and again.command_limit == limit
    header = paths["header"].read_text()
    assert "malloc" not in paths["source"].read_text() and "PAPER_CTRL_N 4" in header


HOSTILE = ('x" */ int injected_symbol = 42; /* \n#define D 0.0\n??/\n*/ void '
           'injected_fn(void) {} /*' + "é" * 3 + "*" * 200)
"""A controller name that would close the comment, declare a symbol, redefine D, use a
trigraph and a line break, and run long (issue 14: a crafted name injected a symbol)."""


def test_a_hostile_controller_name_cannot_inject_code(tmp_path):
    paper = build_parts(RunConfig(), "twin")[1]
    texts = {}
    for label, name in (("benign", "paper"), ("hostile", HOSTILE)):
        out = tmp_path / label
        paths = export(ForceController(paper.filt, 5.0, name), out, "ctrl")
        obj = out / "ctrl.o"
        subprocess.run([GCC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                        "-c", "-o", str(obj), str(paths["source"])],
                       check=True, capture_output=True, text=True, cwd=out)
        texts[label] = paths["header"].read_text() + paths["source"].read_text()
        nm = shutil.which("nm")
        if nm:
            symbols = subprocess.run([nm, str(obj)], capture_output=True, text=True,
                                     check=True).stdout
            assert "injected" not in symbols and "ctrl_step" in symbols
        assert ForceController.load(paths["json"]).name == name  # the file keeps it all
    benign, hostile = texts["benign"], texts["hostile"]
    # the name adds no comment delimiter, no directive, no quote, no line
    for token in ("*/", "/*", "#", '"', "??", "\\"):
        assert hostile.count(token) == benign.count(token), token
    assert hostile.count("\n") == benign.count("\n")
    assert "injected_symbol" in hostile  # its harmless letters are kept, inside a comment


def test_a_hostile_prefix_is_an_error(tmp_path, capsys):
    from sstt_mj.cli import main

    for prefix in ("x;int y", "int", "_Reserved", "é", "a" * 41):
        assert main(["export-c", "--out", str(tmp_path / "c"), "--prefix", prefix]) == 2
        err = capsys.readouterr().err
        assert err.startswith("sstt: error: export-c: prefix") and "Traceback" not in err
