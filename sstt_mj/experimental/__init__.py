"""The experimental substructure: the rig interface (``interface``), the numerical twin
(``twin``), the MuJoCo rig (``mujoco_rig``) and its table drives (``table``), the actuator
models and their interface (``actuator``), and the shipped MJCF assets (``assets``)."""
