"""Old name of :mod:`hardware_bridge.links` (the host's link to a real-time target).

Kept for one release so that scripts importing ``hardware_bridge.rigs`` keep working; the
classes were renamed because "rig" means the experimental substructure
(:class:`sstt_mj.experimental.interface.Rig`): ``RigInterface`` is now ``TargetLink``,
``InProcessRig``/``UdpRig``/``NidaqmxRig`` are ``InProcessTarget``/``UdpTarget``/
``NidaqmxTarget`` and ``RigError`` is ``LinkError``. Import from :mod:`hardware_bridge.links`.
"""

from .links import (NO_DEVICE, DaqmxExperimental, InProcessTarget, LinkError,  # noqa: F401
                    NidaqmxTarget, StepCommand, TargetLink, UdpTarget, require_nidaqmx)

# deprecated aliases (one release)
RigInterface = TargetLink
InProcessRig = InProcessTarget
UdpRig = UdpTarget
NidaqmxRig = NidaqmxTarget
RigError = LinkError
