"""What the compensators know of the real rig: its facts, declared once for every kind.

A compensator knows the rig only through what its engineer has measured or read off a
datasheet - never through the simulated plant's truth. Those facts live in three tables of
the ``[compensator]`` table, shared by every kind; each kind derives its own parameters from
them by a rule stated in its module, and its own table keeps only its design knobs:

``[compensator.drive]`` - the drive from command volts to motor force
    K    -> ``force_per_volt``  force per command volt K_f G_a (N/V)
    f_c  -> ``bandwidth``       current-loop bandwidth (Hz): the closed current loop is
                                close to a first-order lag of this corner
    d    -> ``delay``           computation delay (samples): the command computed at sample k
                                is output over [t_{k+d}, t_{k+d+1})

``[compensator.friction]`` - the friction of the rod and its guides
    F_c  -> ``coulomb``            Coulomb level (N)
    F_s  -> ``static``             static (break-away) level (N); 0: not known, taken as F_c
    v_s  -> ``stribeck_velocity``  Stribeck velocity (m/s)
    lam  -> ``presliding``         pre-sliding length (m): the displacement over which the
                                   friction reverses after a velocity reversal (a bristle of
                                   stiffness sigma_0 = F_c / lam; the Dahl transition length)
    s    -> ``spike_sign``         the sign of e2 = z - x that a positive-to-negative reversal
                                   produces (the rig's sign conventions)
    r    -> ``asymmetry``          the Coulomb level for v < 0 over that for v > 0 (1:
                                   symmetric); F_c is the mean of the two levels, so they are
                                   F_c 2 / (1 + r) for v > 0 and F_c 2 r / (1 + r) for v < 0
    a_1, a_2, a_3 -> ``level_trend``, ``level_sin``, ``level_cos``: the level along the stroke,
                                   a multiplier of the Coulomb level (both directions')
                                   m(p) = 1 + a_1 (2 s - 1) + a_2 sin 2 pi s + a_3 cos 2 pi s,
                                   s = (p - p_0) / L (``milrig identify``'s regression, its
                                   stroke variable s; docs/identify.md); all 0: m = 1
    p_0, L -> ``level_start``, ``level_span``: the stroke positions of s = 0 and s = 1 are
                                   p_0 and p_0 + L (identify: the 1st and 99th percentiles of
                                   the position in steady motion)

``[compensator.noise]`` - the sensors at rest
    B        -> ``force_band``  the no-motion band of e2 (N): |e2| stays inside it at rest
    sigma_p  -> ``position``    rms noise of the stroke position sensor (m)

The defaults are the paper's rig as its authors knew it (the 0.15 V Coulomb step at
150 N/V, section 4; the +-6 N no-motion error, section 5.2) and datasheet values;
``milrig identify`` measures every one of them on a rig's own log. Derived quantities (the
Coulomb step in volts, the drive's pole) are computed when a kind's params are built, never
stored.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .._jit import kernel
from ..schema import Key, SchemaError

TABLES = ("drive", "friction", "noise")
MAX_DELAY = 64    # samples: the longest computation delay the kinds' delay lines hold

_D, _F, _N = (f"compensator.{t}" for t in TABLES)
_POS_SRC = ("rule: no position dependence unless measured (milrig identify writes it when the "
            "log supports it)")
LEVEL_FLOOR = 0.05   # the kernels' floor of the level multiplier m(p) (beyond the span)
KEYS: tuple[Key, ...] = (
    Key(_D, "force_per_volt", float, 150.0, "N/V", "drive's force per command volt K_f G_a",
        0.0, 1e7, lo_open=True,
        source="datasheet K_f = 37 N/A x the paper's amplifier calibration (section 4: "
               "0.15 V = 2 F_c)"),
    Key(_D, "bandwidth", float, 30.0, "Hz", "current-loop bandwidth f_c of the drive",
        0.0, 1e6, lo_open=True,
        source="calibrated estimate: the rig's current loop (motor.current_kp = L 2 pi 30 Hz)"),
    Key(_D, "delay", int, 1, "samples",
        "computation delay d: a command computed at sample k is output from sample k + d",
        0, MAX_DELAY, source="estimate: a real-time loop's one sample (controller.delay)"),
    Key(_F, "coulomb", float, 11.25, "N", "Coulomb friction level F_c", 0.0, 1e5,
        source="paper (section 4: the 0.15 V step = 2 F_c at 150 N/V)"),
    Key(_F, "static", float, 0.0, "N",
        "static (break-away) friction level F_s, at least F_c; 0: not known, taken as F_c",
        0.0, 1e5, source="rule: nothing in the paper or the datasheet gives a stiction level"),
    Key(_F, "stribeck_velocity", float, 0.01, "m/s", "Stribeck velocity v_s", 0.0, 10.0,
        lo_open=True, source="estimate: a lubricated rod seal"),
    Key(_F, "presliding", float, 4e-5, "m",
        "pre-sliding length: the displacement over which the friction reverses", 0.0, 1.0,
        lo_open=True, source="estimate: tens of microns, as for lubricated steel contacts"),
    Key(_F, "spike_sign", int, -1, "-",
        "sign of e2 produced by a positive-to-negative reversal (docs/compensator.md)",
        choices=(-1, 1), source="derived from the sign conventions"),
    Key(_F, "asymmetry", float, 1.0, "-",
        "direction asymmetry r: the Coulomb level for v < 0 over that for v > 0 (coulomb is "
        "their mean)", 0.0, 1e3, lo_open=True,
        source="rule: symmetric unless measured (milrig identify writes it when the log "
               "supports it)"),
    Key(_F, "level_trend", float, 0.0, "-",
        "the level along the stroke: the linear trend a_1 of the multiplier m = 1 + a_1 (2 s - 1) "
        "+ a_2 sin 2 pi s + a_3 cos 2 pi s, s = (p - level_start) / level_span", -1.0, 1.0,
        source=_POS_SRC),
    Key(_F, "level_sin", float, 0.0, "-",
        "the level along the stroke: a_2, of sin 2 pi s (level_trend)", -1.0, 1.0,
        source=_POS_SRC),
    Key(_F, "level_cos", float, 0.0, "-",
        "the level along the stroke: a_3, of cos 2 pi s (level_trend)", -1.0, 1.0,
        source=_POS_SRC),
    Key(_F, "level_start", float, 0.0, "m",
        "the level along the stroke: the position p_0 of s = 0 (level_trend)", -10.0, 10.0,
        source=_POS_SRC),
    Key(_F, "level_span", float, 1.0, "m",
        "the level along the stroke: the span L, s = 1 at level_start + L (level_trend)",
        0.0, 10.0, lo_open=True, source=_POS_SRC),
    Key(_N, "force_band", float, 6.0, "N", "no-motion band of the force error e2 (|e2| at rest)",
        0.0, 1e5, lo_open=True, source="paper (section 5.2, Fig. 8: within +-6 N)"),
    Key(_N, "position", float, 2e-6, "m", "rms noise of the stroke position sensor", 0.0, 1.0,
        source="estimate: the rig's position sensor (sensors.position_noise)"),
)


class Drive(NamedTuple):
    force_per_volt: float
    bandwidth: float
    delay: int


class Friction(NamedTuple):
    coulomb: float
    static: float
    stribeck_velocity: float
    presliding: float
    spike_sign: int
    asymmetry: float
    level_trend: float
    level_sin: float
    level_cos: float
    level_start: float
    level_span: float


class Noise(NamedTuple):
    force_band: float
    position: float


class Facts(NamedTuple):
    """The rig facts a compensator is built from (validated: see :func:`of`)."""
    drive: Drive
    friction: Friction
    noise: Noise

    @property
    def static(self) -> float:
        """F_s (N): the static level, or F_c where it is not known."""
        f = self.friction
        return f.static if f.static > 0.0 else f.coulomb

    @property
    def coulomb_step(self) -> float:
        """dU = 2 F_c / K (V): the command step that moves the force by the Coulomb change
        of a reversal (the paper's 0.15 V, section 4)."""
        return 2.0 * self.friction.coulomb / self.drive.force_per_volt

    @property
    def coulomb_levels(self) -> tuple[float, float]:
        """(F_+, F_-) (N): the Coulomb levels for v > 0 and v < 0, F_c 2 / (1 + r) and
        F_c 2 r / (1 + r) (their mean is F_c, their ratio r); with r = 1 both are F_c exactly."""
        f = self.friction
        r = f.asymmetry
        return f.coulomb * (2.0 / (1.0 + r)), f.coulomb * (2.0 * r / (1.0 + r))

    @property
    def level_shape(self) -> tuple[int, float, float, float, float, float]:
        """(on, p_0, 1 / L, a_1, a_2, a_3): the level multiplier along the stroke as the
        kernels take it (:func:`level_multiplier`); on = 0 (m = 1, not computed) when
        a_1 = a_2 = a_3 = 0."""
        f = self.friction
        a = (f.level_trend, f.level_sin, f.level_cos)
        return (int(any(x != 0.0 for x in a)), f.level_start, 1.0 / f.level_span, *a)


def _values(table, cls):
    return cls(*(getattr(table, name) for name in cls._fields))


def of(section) -> Facts:
    """The facts of a validated ``[compensator]`` table (its ``drive``, ``friction`` and
    ``noise`` sub-tables); a SchemaError names a key that contradicts another."""
    f = Facts(_values(section.drive, Drive), _values(section.friction, Friction),
              _values(section.noise, Noise))
    if 0.0 < f.friction.static < f.friction.coulomb:
        raise SchemaError(f"{_F}.static: must be 0 (not known) or at least {_F}.coulomb "
                          f"({f.friction.coulomb:g} N), got {f.friction.static:g}")
    fr = f.friction
    if abs(fr.level_trend) + math.hypot(fr.level_sin, fr.level_cos) >= 1.0:
        raise SchemaError(f"{_F}.level_trend, level_sin, level_cos: abs(level_trend) + "
                          f"hypot(level_sin, level_cos) must be below 1 (the level multiplier "
                          f"stays positive over the stroke), got {fr.level_trend:g}, "
                          f"{fr.level_sin:g}, {fr.level_cos:g}")
    return f


@kernel
def level_multiplier(on, start, inv_span, a1, a2, a3, p):
    """m(p) = max(1 + a_1 (2 s - 1) + a_2 sin 2 pi s + a_3 cos 2 pi s, LEVEL_FLOOR),
    s = (p - p_0) / L, the arguments those of :attr:`Facts.level_shape`; 1.0 exactly when
    ``on`` is 0 (a kernel: the compensators call it per sample)."""
    if on == 0:
        return 1.0
    s = (p - start) * inv_span
    w = 2.0 * math.pi * s
    m = 1.0 + a1 * (2.0 * s - 1.0) + a2 * math.sin(w) + a3 * math.cos(w)
    return m if m > LEVEL_FLOOR else LEVEL_FLOOR
