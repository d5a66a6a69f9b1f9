"""Numerical models run in the rig's real-time computer: suspension, structure, road input."""
