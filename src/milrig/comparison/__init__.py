"""Compensators judged side by side: ``milrig compare`` (:mod:`.compare`, the robustness map of
rigs :mod:`.rig_map`, the named variants :mod:`.variants`), ``milrig faults``
(:mod:`.fault_injection`) and ``milrig replay``, a compensator over a recorded log
(:mod:`.log_replay`); with their figures (:mod:`.figures`, :mod:`.fault_figures`)."""
