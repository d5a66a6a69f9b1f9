"""Named variants of the paper's compensator, as config overrides, for the experiments that
judge compensators side by side (``milrig compare``, ``milrig faults``):

* ``complete-2step``: the complete algorithm with two steps (paper section 7);
* ``complete-resync``, ``complete-2step-resync``: the same with the velocity check running at
  every sample (``compensator.paper.resync_always``, milrig's extension, not the paper's method).
"""

from __future__ import annotations

from ..errors import UserError

_COMPLETE = ("compensator.kind=complete",)
_TWO = ("compensator.paper.steps=2",)
_ALWAYS = ("compensator.paper.resync_always=true",)

PAPER: dict[str, tuple[str, ...]] = {
    "complete-2step": (*_COMPLETE, *_TWO),
    "complete-resync": (*_COMPLETE, *_ALWAYS),
    "complete-2step-resync": (*_COMPLETE, *_TWO, *_ALWAYS),
}


def check(base, name: str, overrides) -> None:
    """The compensator ``name`` (given as config ``overrides``) on the config ``base``: a
    config that one of the variants above cannot take (``resync_delay = 0`` for a ``-resync``
    variant) is one error naming the variant and what it sets, not the key the user never set."""
    from .. import config as config_mod

    try:
        config_mod.apply_overrides(base, tuple(overrides))
    except UserError as e:
        if name not in PAPER:
            raise
        sets = ", ".join(o for o in PAPER[name] if o not in _COMPLETE)
        raise UserError(f"--kinds: {name} (the paper's compensator with {sets}) cannot run on "
                        f"this config ({e}); leave it out by naming the compensators with "
                        "--kinds") from None
