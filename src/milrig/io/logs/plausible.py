"""Plausibility of a log's signals: ranges, signs and units that no rig has are refused or warned.

Run by :func:`milrig.io.logs.read_log` on every log it reads, after the units are converted to
SI and the samples put on the control-rate grid, so every command that takes a log gets the
same checks. A value is judged on robust statistics (the 0.1 and 99.9 percentiles of the
finite samples, evenly thinned to :data:`SAMPLES`), so a few glitches never decide. Each bound
below is declared once, with its reason; each message names the column and the fix (the unit
that would fit, the option).

Refused (a :class:`LogError`, one line; the reader prefixes the file):

- **stroke** - half the stroke's range beyond :data:`MAX_STROKE` (a stroke in mm read as m);
- **force** - a demand, load-cell or error force beyond :data:`MAX_FORCE`;
- **load-cell sign** - with z and x both read and the stroke moving both ways, x falling as z rises
  (regression slope of x on z below :data:`REVERSED_SLOPE` with correlation below
  :data:`REVERSED_CORRELATION`): a force loop makes x follow z with a slope near +1, so a
  slope near -1 is a load cell wired or mounted the other way round (``--units x=-N``).

Warned about (the log is used as read):

- **velocity** - the stroke's speed beyond :data:`MAX_SPEED` (a wrong rate or stroke unit);
- **force too small** - a load cell spanning less than :data:`MIN_FORCE_SPAN` (a force error,
  in a log without x, less than :data:`MIN_ERROR_SPAN`) while the stroke moves both ways:
  forces in kN read as N;
- **command, current** - beyond :data:`MAX_COMMAND` / :data:`MAX_CURRENT` (mV or mA read as V
  or A); refused instead where the command computes with that role (``need``: identify's u).

The checks are edge validation: no kernel repeats them.
"""

from __future__ import annotations

import numpy as np

from . import units as units_mod
from .source import LogError

# --- bounds, each with its reason -------------------------------------------------------------
# m: half the stroke's range. Suspension test rigs with a linear motor travel at most about
# +-0.5 m (most +-0.05 to +-0.25 m; long-stroke hydraulic rigs as much): more is a unit error.
MAX_STROKE = 0.5
# m/s: the fastest suspension test rigs (damper dynamometers, linear motors) reach 5-10 m/s.
MAX_SPEED = 10.0
# N: the largest servo-hydraulic suspension and vehicle test rigs deliver about 1e5 N; ten times
# that is no rig's force.
MAX_FORCE = 1e6
# V: analog drive commands are +-10 V (some +-15 or +-24 V); beyond 100 V it is not volts.
MAX_COMMAND = 100.0
# A: linear motors and servo amplifiers draw at most a few hundred A.
MAX_CURRENT = 1000.0
# N: a stroke moving through reversals drags the rig's friction along, so the load cell spans
# at least about twice its Coulomb level: several N on any rig. Less than this is forces logged
# in kN and read as N.
MIN_FORCE_SPAN = 1.0
# N: the force error alone (a log without x) spans its friction spikes and the load cell's
# noise; a good loop may keep it small, so the bound is ten times lower (a 15 mN noise alone
# spans it).
MIN_ERROR_SPAN = 0.1
# m: the rig is taken to be moving (sign and kN checks) when its stroke has gone both ways by
# at least this much (a reversal, which friction and the demand both follow).
MOVING_STROKE = 1e-3
# x against z while the rig moves: slope of the least-squares line (about +1 in a force loop:
# above +0.9 on milrig's simulated rigs, tested), and a correlation that makes it more than
# noise (a slow road on the default rig: about +0.2, for friction is large against its demand).
REVERSED_SLOPE = -0.5
REVERSED_CORRELATION = -0.1
PERCENTILES = (0.1, 99.9)
# statistics are taken on at most about this many evenly spaced samples (a 10-minute log at
# 1 kHz costs a few ms, not a tenth of a second); the percentiles above stay robust
SAMPLES = 1 << 15
FORCES = ("z", "x", "e2")


def check(signals: dict[str, np.ndarray], sources: dict[str, str], units: dict[str, str],
          rate: float, path: str, need: tuple[str, ...] = ()) -> list[str]:
    """Refuse (LogError) or warn about implausible signals; returns the warnings (one line
    each, starting with ``path``). ``signals`` in SI on the grid of ``rate`` Hz, ``sources``
    and ``units`` the column and the unit each role was read from; ``need``: the roles the
    command computes with - a command or current beyond its bound is refused there (identify
    fits the drive's gain on u: in mV it would be 1000 times off), warned about elsewhere."""
    warnings: list[str] = []
    stroke = _half_range(signals["position"]) if "position" in signals else None
    if stroke is not None:
        half, lo, hi = stroke
        if half > MAX_STROKE:
            raise LogError(f"column {sources['position']!r} (position): the stroke spans "
                           f"+-{half:.3g} m ({lo:.6g} to {hi:.6g} m), more than the +-"
                           f"{MAX_STROKE:g} m any suspension rig travels; "
                           + _unit_hint("position", units, 1e-3))
    for role in FORCES:
        if role in signals and not _computed(role, sources):
            peak = _peak(signals[role])
            if peak > MAX_FORCE:
                raise LogError(f"column {sources[role]!r} ({role}): forces up to {peak:.3g} N, "
                               f"more than the {MAX_FORCE:g} N any test rig delivers; "
                               + _unit_hint(role, units, 1e-3))
    moving = stroke is not None and _swing(signals["position"]) >= MOVING_STROKE
    if moving and "z" in signals and "x" in signals:
        _check_sign(signals["z"], signals["x"], sources, units, stroke[0])
    if stroke is not None and signals["position"].size > 1:
        speed = _peak(np.diff(signals["position"]) * rate)
        if speed > MAX_SPEED:
            warnings.append(f"{path}: column {sources['position']!r} (position): the stroke moves "
                            f"at up to {speed:.3g} m/s, faster than the {MAX_SPEED:g} m/s of any "
                            f"suspension rig; check the rate ({rate:g} Hz) and the stroke's unit "
                            f"(--units position=UNIT)")
    if moving:
        role = "x" if "x" in signals else "e2" if "e2" in signals else None
        least = MIN_FORCE_SPAN if role == "x" else MIN_ERROR_SPAN
        if role is not None:
            span = _span(signals[role])
            if span < least:
                fix = " ".join(f"--units {r}={units_mod.scaled(units[r], 'force', 1e3) or 'kN'}"
                               for r in FORCES if r in signals and not _computed(r, sources))
                warnings.append(f"{path}: column {sources[role]!r} ({role}) spans only "
                                f"{span:.3g} N while the stroke moves +-{stroke[0] * 1e3:.3g} mm, "
                                f"less than the {least:g} N friction alone gives; "
                                f"logged in kN? pass {fix}")
    for role, bound, unit, dim in (("u", MAX_COMMAND, "V", "voltage"),
                                   ("current", MAX_CURRENT, "A", "current")):
        if role in signals:
            peak = _peak(signals[role])
            if peak > bound:
                smaller = units_mod.scaled(units.get(role, unit), dim, 1e-3)
                fix = f"did you mean --units {role}={smaller}?" if smaller else \
                    f"check its unit (--units {role}=UNIT)"
                text = (f"column {sources[role]!r} ({role}): values up to {peak:.3g} {unit}, "
                        f"more than the {bound:g} {unit} of any rig's "
                        f"{'drive command' if role == 'u' else 'motor'}; {fix}")
                if role in need:
                    raise LogError(text)
                warnings.append(f"{path}: {text}")
    return warnings


def follow(z: np.ndarray, x: np.ndarray) -> tuple[float, float] | None:
    """(slope, correlation) of the least-squares line x = slope z + c over the finite samples
    (thinned to :data:`SAMPLES`); None when either does not vary."""
    step = max(1, z.size // SAMPLES)
    z, x = z[::step], x[::step]
    ok = np.isfinite(z) & np.isfinite(x)
    if ok.sum() < 3:
        return None
    dz, dx = z[ok] - z[ok].mean(), x[ok] - x[ok].mean()
    # sums, not BLAS dot products: a BLAS call may wait for its threads on a busy machine
    vz, vx = float(np.sum(dz * dz)), float(np.sum(dx * dx))
    if vz <= 0.0 or vx <= 0.0:
        return None
    cov = float(np.sum(dz * dx))
    return cov / vz, cov / float(np.sqrt(vz * vx))


def _check_sign(z: np.ndarray, x: np.ndarray, sources, units, half: float) -> None:
    fit = follow(z, x)
    if fit is None:
        return
    slope, corr = fit
    if slope < REVERSED_SLOPE and corr < REVERSED_CORRELATION:
        unit = units.get("x", "N")
        raise LogError(f"column {sources['x']!r} (x) reads against the demand {sources['z']!r} "
                       f"(z) while the stroke moves +-{half * 1e3:.3g} mm: x = {slope:.2f} z + c, "
                       f"correlation {corr:.2f}, where a force loop gives about +1; the load "
                       f"cell's sign is reversed: pass --units x={units_mod.negated(unit)} "
                       "(negated), or --column x=NAME of the right column")


def _computed(role: str, sources: dict[str, str]) -> bool:
    """True for e2 computed as z - x (its unit is theirs)."""
    return role == "e2" and sources.get("e2") == f"{sources.get('z')} - {sources.get('x')}"


def _finite(v: np.ndarray) -> np.ndarray:
    """The finite values of ``v``, evenly thinned to about :data:`SAMPLES`."""
    v = v[::max(1, v.size // SAMPLES)]
    ok = np.isfinite(v)
    return v if ok.all() else v[ok]


def _half_range(v: np.ndarray) -> tuple[float, float, float] | None:
    f = _finite(v)
    if f.size == 0:
        return None
    lo, hi = np.percentile(f, PERCENTILES)
    return float(hi - lo) / 2.0, float(lo), float(hi)


def _swing(p: np.ndarray) -> float:
    """The smaller of the stroke's largest rise and largest fall (m): how far it went both ways."""
    f = _finite(p)
    if f.size < 2:
        return 0.0
    rise = float(np.max(f - np.minimum.accumulate(f)))
    fall = float(np.max(np.maximum.accumulate(f) - f))
    return min(rise, fall)


def _span(v: np.ndarray) -> float:
    r = _half_range(v)
    return 0.0 if r is None else 2.0 * r[0]


def _peak(v: np.ndarray) -> float:
    f = _finite(v)
    return float(np.percentile(np.abs(f), PERCENTILES[1])) if f.size else 0.0


def _unit_hint(role: str, units: dict[str, str], ratio: float) -> str:
    stated = units.get(role, units_mod.SI[_DIMENSION[role]])
    smaller = units_mod.scaled(stated, _DIMENSION[role], ratio)
    if smaller is None:
        return f"check its unit (read as {stated}): pass --units {role}=UNIT"
    return f"read as {stated}: did you mean --units {role}={smaller}?"


_DIMENSION = {"position": "length", "z": "force", "x": "force", "e2": "force"}
