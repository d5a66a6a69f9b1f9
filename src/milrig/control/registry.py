"""Every compensator kind, one line each, and building one from its config table.

A kind is the record a compensator module defines (``KIND``, a
:class:`milrig.control.interface.Kind`, checked where it is built) and, for a record with
variants, the variant's arguments. Adding a compensator is its own module and one line in
:data:`KINDS`; importing this module registers nothing and checks nothing (each record was
checked by its own module). The ``[compensator]`` table holds ``kind`` and the common
:data:`COMMON_KEYS` (the fault bounds and output limit of
:class:`~milrig.control.interface.Guard`), the rig facts every kind is built from
(``[compensator.drive]``, ``[compensator.friction]``, ``[compensator.noise]``: :mod:`.facts`),
and for each record a sub-table of its own design knobs (``[compensator.paper]``, ...),
declared by its ``keys``. A record's ``params(table, facts, guard, rate)`` derives the
kernel's params from its table and the facts.

:func:`build` makes the kernel's params from a validated table and the control rate;
:func:`from_table` does the same from a plain mapping (a TOML ``[compensator]`` table), with
validation - all without the rest of milrig's configuration, so a real-time loop needs only
``milrig.control``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from ..schema import Key, SchemaError, plain, suggest, table_class, validate_table
from . import coulomb, dither, dob, facts, interface, lugre, paper, predictive, shaped


class Entry(NamedTuple):
    """One kind name: the record it builds from and the arguments its ``params`` takes."""
    kind: interface.Kind
    variant: dict


KINDS: dict[str, Entry] = {
    "none": Entry(paper.KIND, {"mode": "none"}),
    "complete": Entry(paper.KIND, {"mode": "complete"}),
    "profile-only": Entry(paper.KIND, {"mode": "profile-only"}),
    "threshold-only": Entry(paper.KIND, {"mode": "threshold-only"}),
    "coulomb": Entry(coulomb.KIND, {}),
    "lugre": Entry(lugre.KIND, {}),
    "dob": Entry(dob.KIND, {}),
    "shaped": Entry(shaped.KIND, {}),
    "predictive": Entry(predictive.KIND, {}),
    "dither": Entry(dither.KIND, {}),
}

# every record behind the kinds, once each, in the order of KINDS
RECORDS: tuple[interface.Kind, ...] = tuple(dict.fromkeys(e.kind for e in KINDS.values()))

# Kind names that are a kind with some of its design knobs set: the paper's two-step variant
# (section 7) and milrig's velocity check at every sample. Each is resolved where a table is
# validated (here, and in milrig.config) into ``kind`` and the keys it sets, so there is one
# compensator behind it and a validated table never holds the alias; a key it sets that is
# also given with another value is refused, naming both.
KIND_ALIASES: dict[str, tuple[str, dict[str, Any]]] = {
    "complete-2step": ("complete", {"paper.steps": 2}),
    "complete-resync": ("complete", {"paper.resync_always": True}),
    "complete-2step-resync": ("complete", {"paper.steps": 2, "paper.resync_always": True}),
}

# every name compensator.kind takes, in the order the help and error messages list them
KIND_NAMES: tuple[str, ...] = tuple(
    n for k in KINDS for n in (k, *(a for a, (t, _) in KIND_ALIASES.items() if t == k)))


def alias_meaning(name: str) -> str:
    """What the alias ``name`` stands for, e.g. ``kind = complete, paper.steps = 2``."""
    target, sets = KIND_ALIASES[name]
    return ", ".join([f"kind = {target}", *(f"{k} = {_toml(v)}" for k, v in sets.items())])


def _toml(v) -> str:
    return ("true" if v else "false") if isinstance(v, bool) else str(v)


def resolve_kind(flat: dict[str, Any], given: Mapping[str, Any] | None = None,
                 prefix: str = "compensator") -> dict[str, Any]:
    """``flat`` (``{"compensator.kind": ..., "compensator.paper.steps": ...}``, full names) with
    an alias of :data:`KIND_ALIASES` as ``kind`` replaced by its kind and the keys it sets.

    ``given`` holds the keys given together with (or after) the alias, as
    ``{full name: value}``; one of them that the alias sets to another value is refused with
    one line naming both keys (default: every key of ``flat``). Other keys of ``flat`` (an
    earlier config's, the defaults) are replaced."""
    name = flat.get(f"{prefix}.kind")
    if not isinstance(name, str) or name not in KIND_ALIASES:
        return flat
    target, sets = KIND_ALIASES[name]
    given = flat if given is None else given
    out = dict(flat)
    out[f"{prefix}.kind"] = target
    for key, value in sets.items():
        path = f"{prefix}.{key}"
        if path in given and plain(given[path]) != value:
            raise SchemaError(f"{prefix}.kind = {name!r} sets {path} = {_toml(value)}, but "
                              f"{path} = {_toml(given[path])} is given too; give kind = "
                              f"{target!r} with {path} = {_toml(given[path])}, or drop {path}")
        out[path] = value
    return out


_C = "compensator"

# Short names that the project's first contract gave four [compensator.paper] keys: "steps" in
# the [compensator] table means "paper.steps" (milrig.config takes the same names).
ALIASES: dict[str, tuple[str, str]] = {n: (paper.KIND.table, n)
                                       for n in ("steps", "force_threshold", "horizon", "buffer")}

# The kinds and [compensator] sub-tables of the simulation-only references
# (milrig.sim.references holds their kernels): they see the rig's truth, so a
# config file may hold their tables (milrig writes them), and a real-time build, with nothing to
# run them on, takes the tables and leaves them aside.
SIMULATION_ONLY: tuple[str, ...] = ("oracle", "ideal")
# their keys, declared here with their names so that the config's schema needs nothing of sim/
SIMULATION_ONLY_KEYS: tuple[Key, ...] = (
    Key("compensator.oracle", "offset", float, 0.0, "s",
        "oracle (simulation only): trigger this long after the true reversal (negative: before)",
        -1.0, 1.0, source="paper (Fig. 10: offsets of +-5 and +-15 ms)"),
    Key("compensator.ideal", "gain", float, 1.0, "-",
        "ideal canceller (simulation only): fraction of the true friction force fed forward",
        0.0, 2.0, source="choice"),
)

COMMON_KEYS: tuple[Key, ...] = (
    Key(_C, "kind", str, "none", "-",
        "compensation algorithm: the paper's (complete, profile-only, threshold-only - Table 1), "
        "none, or another kind (docs/compensator.md); "
        + "; ".join(f"{a}: {alias_meaning(a)}" for a in KIND_ALIASES),
        choices=KIND_NAMES, source="choice"),
    Key(_C, "apply", bool, True, "-",
        "false: detect and trigger but output u_c = 0 (detection-only tests, Figs 12-13)",
        source="choice"),
    Key(_C, "fault_force", float, 1e5, "N",
        "a force error beyond this is a faulty sample: output held", 0.0, 1e12, lo_open=True,
        source="estimate"),
    Key(_C, "fault_position", float, 10.0, "m",
        "a position beyond this is a faulty sample: output held", 0.0, 1e6, lo_open=True,
        source="estimate"),
    Key(_C, "limit", float, 1.0, "V", "|u_c| never exceeds this", 0.0, 10.0, lo_open=True,
        source="estimate"),
)


def table_keys() -> tuple[Key, ...]:
    """The keys of the rig facts' tables and of every kind's own table."""
    return (*facts.KEYS, *(k for r in RECORDS for k in r.keys))


def guard(section) -> interface.Guard:
    return interface.Guard(section.fault_force, section.fault_position, section.limit,
                           int(section.apply))


def build(section, rate: float):
    """The params of the compensator that a validated ``[compensator]`` table selects.

    ``section`` has the common keys as attributes and each kind's table as an attribute
    named by its record's ``table``.
    """
    return build_kind(section.kind, section, rate)


def build_kind(name: str, section, rate: float):
    """The params of kind ``name`` from the tables of ``section`` (whatever kind it selects)."""
    if name not in KINDS:
        raise SchemaError(f"compensator.kind: {name!r} is not a real-time compensator "
                          f"(one of {', '.join(KINDS)})")
    entry = KINDS[name]
    table = getattr(section, entry.kind.table)
    return entry.kind.params(table, facts.of(section), guard(section), rate, **entry.variant)


def check(section, rate: float) -> None:
    """Validate the facts and every kind's table at ``rate`` (cross-key rules), whatever
    kind is chosen; the output limit against what the chosen kind asks for (the facts are
    shared, so another kind's step may need more than this kind's limit)."""
    g = guard(section)
    f = facts.of(section)
    chosen = KINDS[section.kind].kind if section.kind in KINDS else None
    for r in RECORDS:
        t = getattr(section, r.table)
        r.check(t, f, rate)
        if r is chosen and r.check_guard is not None:
            r.check_guard(t, f, g)


def needs(kind: str) -> tuple[str, ...]:
    """Observation fields the kind uses (a log replayed through it must provide them)."""
    return KINDS[kind].kind.needs


def output_signals(kind: str) -> Mapping[str, interface.Signal | None]:
    """What each Output slot (and so each diagnostic column of a run's trace) carries for
    ``kind`` (an alias: its kind's): its record's ``outputs``."""
    return KINDS[KIND_ALIASES.get(kind, (kind,))[0]].kind.outputs


def initial_state(p):
    """The start-up state of the compensator whose params are ``p`` (its record found from their
    type: :func:`milrig.control.interface.kind_of`)."""
    return interface.kind_of(type(p)).initial_state(p)


# --- tables from plain mappings (no milrig.config needed) -----------------------------------

KINDS_TABLE_KEYS = {**{t: tuple(k for k in facts.KEYS if k.section == f"{_C}.{t}")
                       for t in facts.TABLES},
                    **{r.table: r.keys for r in RECORDS}}

_TableClasses = {name: table_class(f"{name.capitalize()}Table", keys, module=__name__)
                 for name, keys in KINDS_TABLE_KEYS.items()}
_Section = table_class("CompensatorTable", COMMON_KEYS, children=tuple(_TableClasses),
                       module=__name__)
for _cls in (*_TableClasses.values(), _Section):
    globals()[_cls.__name__] = _cls  # importable by name, so tables pickle


def section_from_mapping(table: Mapping[str, Any], origin: str = "compensator table"):
    """A validated ``[compensator]`` table from a mapping like a parsed TOML table: any table a
    config file's ``[compensator]`` takes, with the short names of :data:`ALIASES` and the
    simulation-only references' sub-tables (:data:`SIMULATION_ONLY`, left aside)."""
    if not isinstance(table, Mapping):
        raise SchemaError(f"{_C}: must be a table (a mapping of keys to values) in {origin}, "
                          f"got {type(table).__name__}")
    flat: dict[str, Any] = {}
    known = {k.name for k in COMMON_KEYS}
    for name, value in table.items():
        if not isinstance(name, str):
            raise SchemaError(f"{_C}: key {name!r} is not a name in {origin}")
        if name in _TableClasses or name in SIMULATION_ONLY:
            if not isinstance(value, Mapping):
                raise SchemaError(f"{_C}.{name}: must be a table in {origin}")
            if name in SIMULATION_ONLY:
                continue
            sub_known = {k.name for k in KINDS_TABLE_KEYS[name]}
            for sub, v in value.items():
                if sub not in sub_known:
                    raise SchemaError(f"{_C}.{name}.{sub}: unknown key in {origin}"
                                      f"{suggest(sub, sub_known)}")
                _put(flat, f"{_C}.{name}.{sub}", v, origin)
        elif name in known:
            flat[f"{_C}.{name}"] = value
        elif name in ALIASES:
            _put(flat, f"{_C}.{'.'.join(ALIASES[name])}", value, origin)
        else:
            raise SchemaError(f"{_C}.{name}: unknown key in {origin}"
                              f"{suggest(name, [*known, *ALIASES, *_TableClasses])}")
    flat = resolve_kind(flat)   # complete-2step: kind complete, paper.steps 2
    if flat.get(f"{_C}.kind") in SIMULATION_ONLY:
        raise SchemaError(f"{_C}.kind: {flat[f'{_C}.kind']!r} is a simulation-only reference "
                          f"(it sees the rig's truth), not a real-time compensator")
    tables = {name: cls(**validate_table(KINDS_TABLE_KEYS[name], flat))
              for name, cls in _TableClasses.items()}
    return _Section(**validate_table(COMMON_KEYS, flat), **tables)


def _put(flat: dict, path: str, value, origin: str) -> None:
    """One key into ``flat``; a key given twice (by its short and its full name) is refused."""
    if path in flat:
        raise SchemaError(f"{path}: given twice in {origin} (by its short and its full name)")
    flat[path] = value


def from_table(table: Mapping[str, Any], rate: float, origin: str = "compensator table"):
    """Params of the compensator described by a plain ``[compensator]`` mapping at ``rate`` (Hz)."""
    if not (isinstance(rate, int | float | np.integer | np.floating)
            and not isinstance(rate, bool | np.bool_) and 0 < float(rate) < float("inf")):
        raise SchemaError(f"rate: must be a positive number of Hz, got {rate!r}")
    section = section_from_mapping(table, origin)
    return build(section, float(rate))
