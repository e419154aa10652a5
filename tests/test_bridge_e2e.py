"""End to end: the host runs the paper case against ``rig-emulator`` over loopback UDP.

The emulator (a subprocess) runs the same rig and the same ForceController (loaded from the
plain controller file the test saves) with the same arithmetic as the in-process run, and
the protocol carries float64 unchanged, so the responses must agree to round-off; they do
to the bit, and the test asserts 1e-12 of the peak. Pacing is real time at 1 kHz; timing on
a loaded 2-core machine is reported (printed), not asserted.
"""

import numpy as np
import pytest

from hardware_bridge.faults import EmulatorProcess
from hardware_bridge.host import run_config
from hardware_bridge.links import UdpTarget
from hardware_bridge.safety import SafetyLimits, outgoing_violations
from hardware_bridge.target import build_parts, mujoco_available
from sstt_mj.config import RunConfig
from sstt_mj.assemble import run

WIDE = SafetyLimits(stroke_m=1.0)
"""The embedded motion needs ~264 mm of stroke in 3 s (README); end stops are off for these
runs and the stroke limit is widened so that the comparison covers the whole 3 s."""


@pytest.mark.parametrize("kind", ["twin", "mujoco"])
def test_host_over_udp_matches_the_in_process_run(tmp_path, kind):
    if kind == "mujoco" and not mujoco_available()[0]:
        pytest.skip(f"MuJoCo rig not available: {mujoco_available()[1]}")
    cfg = RunConfig().replace(motion={"duration_s": 3.0, "pga_of": "record"},
                              rig={"kind": kind, "end_stops": False})
    cfg.save(tmp_path / "config.toml")
    build_parts(cfg)[1].save(tmp_path / "controller.json")
    ref = run(cfg).histories

    sent = []
    rig = UdpTarget(("127.0.0.1", 9), on_send=sent.append)
    emu = EmulatorProcess(rig.address, ["--rig", kind, "--config", tmp_path / "config.toml",
                                        "--controller", tmp_path / "controller.json",
                                        "--stroke-limit", "1.0", "--watchdog-ms", "2000"])
    try:
        rig.set_peer(emu.address)
        res = run_config(cfg, rig, limits=WIDE, sample_timeout_s=1.0,
                         log_path=tmp_path / "host.log")
    finally:
        rig.close()
        code, out, err = emu.wait(30)
    t = res.timing
    print(f"\n{kind} over UDP: {res.message}; {t['cycles']} cycles, missed deadlines "
          f"{t['missed_deadlines']}; lateness p50/p99/max {t['lateness']['p50_ms']:.3f}/"
          f"{t['lateness']['p99_ms']:.3f}/{t['lateness']['max_ms']:.3f} ms; round trip "
          f"p50/p99/max {t['rtt']['p50_ms']:.3f}/{t['rtt']['p99_ms']:.3f}/"
          f"{t['rtt']['max_ms']:.3f} ms; rig {res.rig}")
    assert res.completed and res.steps == 3000, res.message
    assert code == 0 and "stopped by the host" in err, (code, out, err)
    for got, want in ((res.top_disp, ref.u[:, -1]), (res.achieved_force, ref.achieved_force)):
        err_rel = np.max(np.abs(got - want)) / np.max(np.abs(want))
        print(f"  max |UDP - in-process| / peak = {err_rel:.1e}")
        assert err_rel <= 1e-12
    assert outgoing_violations(sent, WIDE, cfg.integration.dt_s) == []
