"""``milrig reproduce`` and ``milrig calibrate``: the paper's experiments over seeds
(:mod:`.experiments`), its claims judged by fixed criteria (:mod:`.claims`), the robustness map
and the convergence check, the calibration against the paper's signatures, the report
(:mod:`.report`) and the figures (:mod:`.figures`); :mod:`.reproduce` runs it for the command and
the Python API."""
