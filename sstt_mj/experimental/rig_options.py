"""The MuJoCo rig's options: its table drive, end stops, mount, seals and sensors.

A plain dataclass with no MuJoCo import, so that the configuration's ``[rig]`` section
(:class:`sstt_mj.config.RigConfig`) takes its defaults from here: one place for each
default. :class:`~sstt_mj.experimental.mujoco_rig.MuJoCoRig` takes one.
"""

from __future__ import annotations

from dataclasses import dataclass

from sstt_mj.experimental.table import TABLE_DRIVES

LOAD_CELL_POSITIONS = ("piston", "mount")


@dataclass(frozen=True)
class MuJoCoRigOptions:
    """How the MuJoCo rig is built beyond the physics of the test (the ``[rig]`` keys of
    the same names; the defaults are those of ``RigConfig``).

    Attributes
    ----------
    table : {"ideal", "servo"}
        The table drive (:mod:`sstt_mj.experimental.table`).
    table_mass_kg : float
        The platen's mass [kg].
    servo_bandwidth_hz, servo_damping_ratio : float
        The servo table's closed loop [Hz, -].
    end_stops : bool
        The piston's travel limited at +-stroke limit by stops.
    stop_stiffness_n_per_m, stop_damping_ratio : float
        An end stop's contact [N/m, -] (:func:`stop_solref`).
    mount_stiffness_n_per_m, mount_damping_ratio : float
        The actuator's mount on floor i [N/m, -]; stiffness 0 for a rigid mount.
    load_cell : {"piston", "mount"}
        In line with the piston rod, or between the flexible mount and floor i.
    piston_friction_n : float
        Coulomb friction of the piston's seals [N]; 0 for none.
    noise_seed : int
        Seed of the sensor noise (restarted at every :meth:`MuJoCoRig.reset`).
    accel_noise_rms_m_s2, force_noise_rms_n, displacement_noise_rms_m : float
        RMS of the white noise on the accelerometers, the load cell and the LVDTs.
    """

    table: str = "ideal"
    table_mass_kg: float = 500.0
    servo_bandwidth_hz: float = 10.0
    servo_damping_ratio: float = 0.7
    end_stops: bool = True
    stop_stiffness_n_per_m: float = 5.0e7
    stop_damping_ratio: float = 0.2
    mount_stiffness_n_per_m: float = 0.0
    mount_damping_ratio: float = 0.02
    load_cell: str = "piston"
    piston_friction_n: float = 0.0
    noise_seed: int = 0
    accel_noise_rms_m_s2: float = 0.0
    force_noise_rms_n: float = 0.0
    displacement_noise_rms_m: float = 0.0

    def __post_init__(self) -> None:
        if self.table not in TABLE_DRIVES:
            raise ValueError(f"table must be one of {TABLE_DRIVES}, got {self.table!r}")
        if self.load_cell not in LOAD_CELL_POSITIONS:
            raise ValueError(f"load_cell must be one of {LOAD_CELL_POSITIONS}, "
                             f"got {self.load_cell!r}")
        if self.load_cell == "mount" and not self.mount_stiffness_n_per_m > 0:
            raise ValueError("load_cell 'mount' needs a flexible mount "
                             "(mount_stiffness_n_per_m > 0)")
