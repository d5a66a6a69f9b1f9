"""The MIL loop: assembling the rig from a config, the compiled per-sample loop, runs, metrics."""
