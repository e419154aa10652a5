"""The NI-DAQmx rig is optional: without package, driver or device it says so, clearly."""

import pytest

from hardware_bridge.links import NO_DEVICE, LinkError, NidaqmxTarget, require_nidaqmx
from hardware_bridge.target import build_parts
from sstt_mj.config import RunConfig


def _has_device() -> bool:
    try:
        require_nidaqmx()
    except LinkError:
        return False
    return True


@pytest.mark.skipif(_has_device(), reason="an NI-DAQmx device is present")
def test_no_device_is_a_clear_error():
    ctrl = build_parts(RunConfig(), "twin")[1]
    channels = {"valve": "Dev1/ao0", "table": "Dev1/ao1", "load_cell": "Dev1/ai0",
                "stroke": "Dev1/ai1", "table_accel": "Dev1/ai2",
                "floor_accel": ["Dev1/ai3", "Dev1/ai4"], "floor_disp": ["Dev1/ai5", "Dev1/ai6"]}
    with pytest.raises(LinkError, match=NO_DEVICE) as exc:
        NidaqmxTarget(ctrl, channels, scales={})
    print(exc.value)
