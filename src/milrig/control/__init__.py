"""The rig's real-time controller: motion estimation, force controller, friction compensator."""
