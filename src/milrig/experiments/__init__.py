"""Experiments on the rig: calibration signatures, and (later) the paper's tables and figures."""
