"""Named variants of the paper's compensator, as config overrides, for the experiments that
judge compensators side by side (``milrig compare``, ``milrig faults``). They are the kind
aliases of :data:`milrig.control.registry.KIND_ALIASES`, which ``compensator.kind`` takes too:

* ``complete-2step``: the complete algorithm with two steps (paper section 7);
* ``complete-resync``, ``complete-2step-resync``: the same with the velocity check running at
  every sample (``compensator.paper.resync_always``, milrig's extension, not the paper's method).
"""

from __future__ import annotations

from ..control import registry
from ..errors import UserError

# one source: the kind aliases of the registry, which compensator.kind takes as well
PAPER: dict[str, tuple[str, ...]] = {name: (f"compensator.kind={name}",)
                                     for name in registry.KIND_ALIASES}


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
        sets = registry.alias_meaning(name)
        raise UserError(f"--kinds: {name} ({sets}) cannot run on "
                        f"this config ({e}); leave it out by naming the compensators with "
                        "--kinds") from None
