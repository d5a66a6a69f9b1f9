"""milrig: force-controlled model-in-the-loop test rigs with friction compensation.

milrig parallelises over runs (processes), never inside one: its numerical work is small
matrices and per-sample loops, where a multi-threaded BLAS only adds thread wake-ups (measured:
6.4 ms against 1.2 ms to assemble a rig's parameters on 2 busy cores). So, unless the user has
already chosen, BLAS pools started after this import use one thread.
"""

import os as _os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")
