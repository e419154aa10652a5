"""The experimental substructure: the rig interface, the numerical twin, the MuJoCo rig, the actuator models and the shipped MJCF assets."""
