"""Hardware bridge: maps the run-time controller onto a physical rig (docs/hardware_bridge.md).

The 4 kHz force loop runs on the real-time target; the host runs the computational
substructure at 1 kHz and exchanges one datagram pair per structural step.

Modules
-------
protocol   the datagram layout (docs/protocol.md): encode, decode, counted rejections
safety     SafetyLimits, checked before anything is sent or applied
target     TargetEngine: the target's 4 kHz force loop around a rig (twin or MuJoCo)
links      TargetLink and InProcessTarget, UdpTarget, NidaqmxTarget (optional extra);
           rigs is its old name (aliases for one release)
emulator   RigEmulator: a target engine behind UDP (``sstt rig-emulator``)
host       HostRuntime: the paced 1 kHz host loop, watchdog, safe state, e-stop
cyclelog   the host's block-flushed cycle log
export_c   the ForceController as portable C99 and as its plain file
faults     a fault-injecting UDP proxy and an emulator launcher (rehearsals, tests)

The commands ``sstt rig-emulator``, ``sstt host`` and ``sstt export-c`` are in
``sstt_mj/cli/bridge.py``.
"""
