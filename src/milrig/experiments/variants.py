"""Named variants of the paper's compensator, as config overrides, for the experiments that
judge compensators side by side (``milrig compare``, ``milrig faults``):

* ``complete-2step``: the complete algorithm with two steps (paper section 7);
* ``complete-resync``, ``complete-2step-resync``: the same with the velocity check running at
  every sample (``compensator.paper.resync_always``, milrig's extension, not the paper's method).
"""

from __future__ import annotations

_COMPLETE = ("compensator.kind=complete",)
_TWO = ("compensator.paper.steps=2",)
_ALWAYS = ("compensator.paper.resync_always=true",)

PAPER: dict[str, tuple[str, ...]] = {
    "complete-2step": (*_COMPLETE, *_TWO),
    "complete-resync": (*_COMPLETE, *_ALWAYS),
    "complete-2step-resync": (*_COMPLETE, *_TWO, *_ALWAYS),
}
