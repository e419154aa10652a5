"""``python -m sstt_mj.coupling.precompile`` reaches every numba kernel of sstt_mj: after it,
each kernel that Python calls has been compiled or loaded in its process (what a later
process then loads from the cache instead of compiling), and every other kernel is called
by one of those (numba compiles a callee with its caller, and caches it with it). A kernel
added without a case that takes it fails here."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHECK = """
from numba.core.registry import CPUDispatcher
from sstt_mj.coupling import precompile
precompile.main()
from sstt_mj.coupling import compiled
from sstt_mj.structure import bouc_wen_compiled
kernels = {f"{m.__name__}.{name}": obj for m in (compiled, bouc_wen_compiled)
           for name, obj in vars(m).items()
           if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == m.__name__}

def callees(obj):   # the kernels a kernel's body names
    g = obj.py_func.__globals__
    return [g[n] for n in obj.py_func.__code__.co_names if isinstance(g.get(n), CPUDispatcher)]

loaded = [k for k, obj in kernels.items() if obj.overloads]
reached, todo = set(), [kernels[k] for k in loaded]
while todo:
    obj = todo.pop()
    if id(obj) not in reached:
        reached.add(id(obj))
        todo.extend(callees(obj))
print("kernels", len(kernels))
print("loaded", len(loaded))
print("missing", ",".join(k for k, obj in kernels.items() if id(obj) not in reached))
"""


def test_precompile_reaches_every_kernel():
    env = dict(os.environ, MUJOCO_GL="egl")
    env.pop("SSTT_PYTHON_LOOP", None)   # the Python loop would compile nothing
    p = subprocess.run([sys.executable, "-c", CHECK], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    lines = dict(line.split(" ", 1) if " " in line else (line, "")
                 for line in p.stdout.splitlines())
    assert "done in" in p.stdout
    assert int(lines["kernels"]) >= 25   # 12 in compiled.py, 13 in bouc_wen_compiled.py
    assert 0 < int(lines["loaded"]) < int(lines["kernels"])   # callees load with callers
    assert lines["missing"].strip() == "", f"kernels no precompile case reaches: {lines['missing']}"
