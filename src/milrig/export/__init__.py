"""The compensator for real-time targets: the C99 library and FMI co-simulation FMUs.

* :mod:`.cparams` - the C structs of ``csrc/milrig.h`` described once (ctypes mirror, C
  initialiser, FMU parameters), and the params of a config as C values (derived by
  :mod:`milrig.control.registry`, the simulator's builder).
* :mod:`.clib` - compiling the library with the system C compiler, calling it through ctypes.
* :mod:`.c` - ``milrig export c``: header, sources, params initialiser, example loop.
* :mod:`.fmu` - ``milrig export fmu``: FMI 3.0 / 2.0 co-simulation FMUs built with FMPy's
  build tooling, and simulating one over a log.
* :mod:`.check` - ``--check LOG``: the built example or FMU over a log against ``milrig replay``.

The C sources (``csrc/<kind>.c``, one per compensator, the shared parts in
``csrc/milrig_parts.h``) are the one other copy of the kernels' logic (``control/``); tests hold
the two bit-equal for every kind.
"""
