"""The physical rig: linear motor with its amplifier, true friction, sensors, hydraulic actuator."""
