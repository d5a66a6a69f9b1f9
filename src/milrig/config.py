"""Configuration: TOML in, typed and validated once, SI units.

Every key lives in :data:`SCHEMA` (a :class:`milrig.schema.Key` each: type, default, unit,
allowed range, meaning, and where the default comes from); that table is the single source for
defaults, validation, ``--set`` overrides and ``docs/config.md``. The rig's keys are declared
here; the ``[compensator]`` table and each compensator's own sub-table (``[compensator.paper]``,
...) are declared by the compensators in :mod:`milrig.control.registry`, and the
simulation-only references' tables (``[compensator.oracle]``, ``[compensator.ideal]``) by
:mod:`milrig.sim.references`, and the ``[structure]`` table by
:mod:`milrig.models.structure`. Derived quantities (amplifier force per volt, filter
coefficients, discretised matrices, durations in samples) are computed when parameters are
built, never stored here.

Tables nest: ``cfg.compensator.paper.steps`` is key ``compensator.paper.steps``, in TOML
``[compensator.paper] steps = 2``. Four keys keep the short names the project's first
contract gave them: ``compensator.steps``, ``compensator.force_threshold``,
``compensator.horizon`` and ``compensator.buffer`` mean the ``[compensator.paper]`` keys of the
same names (:data:`ALIASES`).

Errors are :class:`ConfigError` whose message names the offending key; the CLI turns it into
one line on stderr and exit status 2.
"""

from __future__ import annotations

import dataclasses
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from . import _inputs
from .control import registry as _compensators
from .models import structure as _structure
from .schema import (
    Key,
    SchemaError,
    attr,
    coerce,
    format_value,
    parse_value,
    plain,
    suggest,
    table_class,
)

ConfigError = SchemaError  # a user's configuration mistake; the message names the key

K = Key
_CORE: tuple[Key, ...] = (
    # --- simulation -----------------------------------------------------------------------
    K("sim", "duration", float, 44.0, "s",
      "run length: the scenario's, after any scenario.rest (paper section 6: 44 s road runs)",
      0.0, 7200.0, lo_open=True, source="paper"),
    K("sim", "seed", int, 0, "-", "random seed: road phases and sensor noise", 0, 2**63 - 1, source="choice"),
    K("sim", "rate", float, 1000.0, "Hz", "control (sampling) rate of the real-time loop",
      100.0, 100000.0, source="estimate"),
    K("sim", "substeps", int, 10, "-", "plant integration substeps per control sample", 1, 1000,
      source="rule: the reported RMS figures (means over seeds 0-9) move < 1 % at 4x substeps "
             "(docs/calibration.md)"),
    K("sim", "warmup", float, 1.0, "s",
      "compensator off and metrics not counted for this long from the scenario's start (after "
      "any scenario.rest; paper: after the first second)",
      0.0, 3600.0, source="paper"),
    # --- scenario ---------------------------------------------------------------------------
    K("scenario", "kind", str, "road", "-",
      "road: full MIL loop; sine / constant / still: prescribed stroke, constant force demand",
      choices=("road", "sine", "constant", "still"), source="choice"),
    K("scenario", "force", float, 0.0, "N", "constant force demand z for sine/constant/still",
      -2000.0, 2000.0, source="estimate"),
    K("scenario", "frequency", float, 1.0, "Hz", "sine stroke frequency", 0.0, 100.0,
      lo_open=True, source="paper"),
    K("scenario", "amplitude", float, 0.02, "m", "sine stroke amplitude", 0.0, 0.2, source="paper"),
    K("scenario", "rest", float, 0.0, "s",
      "seconds at rest before the scenario, not part of sim.duration (the trace lasts rest + "
      "duration): the road and the structure models held at the scenario's start, the motor, "
      "friction, sensors (noise on) and controller running; the scenario then starts from its "
      "usual first sample, and sim.warmup (the compensator off, metrics not counted) counts "
      "from the scenario's start", 0.0, 3600.0,
      source="choice (identify needs a log with time at rest: docs/identify.md)"),
    # --- road -------------------------------------------------------------------------------
    K("road", "class", str, "A", "-", "ISO 8608 road class (paper section 4: A, a motorway)",
      choices=tuple("ABCDEFGH"), source="paper"),
    K("road", "speed_kmh", float, 225.0, "km/h",
      "vehicle speed (paper section 4)", 0.0, 1000.0, lo_open=True, source="paper"),
    K("road", "f_min", float, 0.1, "Hz",
      "lowest road frequency (paper section 4)", 0.0, 1000.0, lo_open=True, source="paper"),
    K("road", "f_max", float, 5.0, "Hz",
      "highest road frequency (paper section 4)", 0.0, 1000.0, lo_open=True, source="paper"),
    K("road", "period", float, 10.0, "s", "repeat period of the pseudo-random road (paper section 4)", 0.0,
      3600.0,
      lo_open=True, source="paper"),
    K("road", "waviness", float, 2.0, "-", "ISO 8608 waviness w (ISO 8608: 2)", 0.5, 4.0, source="ISO 8608"),
    # --- numerical models -------------------------------------------------------------------
    K("model", "mass", float, 25.0, "kg", "sprung mass m (paper section 6)", 0.0, 1e5,
      lo_open=True, source="paper"),
    K("model", "stiffness", float, 350.0, "N/m", "suspension spring k (paper section 6)", 0.0, 1e8,
      source="paper"),
    K("model", "damping", float, 50.0, "N s/m", "suspension damper c (paper section 6)", 0.0, 1e6,
      source="paper"),
    K("model", "feedback", str, "command", "-",
      "command: structure model's commanded x_s feeds the suspension model (paper's tests, "
      "Fig. 4/5); measured: the hydraulic actuator's measured position does (Fig. 3)",
      choices=("command", "measured"), source="paper"),
    K("model", "gravity", bool, False, "-", "include m g, with the spring preloaded to hold it",
      source="choice"),
    K("model", "damper_velocity", list, (), "m/s",
      "tabulated damper: velocities (strictly increasing); empty = linear damper c", source="choice"),
    K("model", "damper_force", list, (), "N", "tabulated damper: forces at damper_velocity", source="choice"),
    # --- linear motor -----------------------------------------------------------------------
    K("motor", "ideal", bool, False, "-", "ideal motor: force = K_f G_a u, no dynamics, no limits",
      source="choice"),
    K("motor", "force_constant", float, 37.0, "N/A", "force constant K_f (ServoTube 38 family datasheet)",
      0.0, 1e4, lo_open=True, source="datasheet"),
    K("motor", "resistance", float, 6.8, "ohm", "coil resistance R (ServoTube 38 family datasheet)",
      0.0, 1e4, lo_open=True, source="datasheet"),
    K("motor", "inductance", float, 8.5e-3, "H", "coil inductance L (ServoTube 38 family datasheet)",
      0.0, 10.0, lo_open=True, source="datasheet"),
    K("motor", "back_emf", float, 43.0, "V/(m/s)", "back-EMF constant K_e (ServoTube 38 family datasheet)",
      0.0, 1e4, source="datasheet"),
    K("motor", "amplifier_gain", float, 150.0 / 37.0, "A/V",
      "G_a, current demand per command volt; 150/37 so that 0.15 V = 22.5 N = 2 F_c "
      "(paper section 4: the 0.15 V step equals the Coulomb step)",
      0.0, 1e3, lo_open=True, source="paper"),
    K("motor", "current_kp", float, 1.602, "V/A",
      "current-loop P gain: L * 2 pi 30 Hz, a pole-zero cancelling design of 30 Hz bandwidth", 0.0, 1e6,
      source="calibrated on compensated behaviour: 30 Hz chosen so that two steps beat one "
             "(Table 2) and the error keeps rising after a step (section 7, Fig. 16); those "
             "claims are not independent"),
    K("motor", "current_ki", float, 1281.8, "V/(A s)",
      "current-loop I gain: R * 2 pi 30 Hz (see motor.current_kp)", 0.0, 1e9,
      source="calibrated on compensated behaviour, with motor.current_kp"),
    K("motor", "current_kd", float, 0.0, "V s/A", "current-loop D gain (estimate)", 0.0, 1e3,
      source="estimate"),
    K("motor", "voltage_limit", float, 160.0, "V", "amplifier output voltage limit (estimate)",
      0.0, 1e4, lo_open=True, source="estimate"),
    K("motor", "current_limit", float, 10.0, "A", "amplifier peak current (estimate)",
      0.0, 1e3, lo_open=True, source="estimate"),
    K("motor", "force_limit", float, 370.0, "N", "motor peak force (estimate)", 0.0, 1e5,
      lo_open=True, source="estimate"),
    K("motor", "moving_mass", float, 0.5, "kg",
      "mass between the friction interface and the load cell (estimate)", 0.0, 1e3, source="estimate"),
    K("motor", "gain_error", float, -0.05, "-",
      "relative error of the drive's true force per volt K_f G_a against the datasheet values "
      "that the feed-forward and the compensation steps assume; 0: none",
      -0.5, 0.5, source="estimate: NdFeB magnets lose about 0.1 %/K of flux and datasheets rate "
                        "K_f at 25 C, so magnets 50 K warmer give -5 %"),
    # --- force ripple -----------------------------------------------------------------------
    K("ripple", "enabled", bool, True, "-",
      "position-periodic motor force: detent force and thrust ripple (plant/ripple.py)", source="choice"),
    K("ripple", "pitch", float, 0.0512, "m",
      "magnetic pitch N-N of the thrust rod (one electrical period)", 0.0, 10.0, lo_open=True,
      source="datasheet of the ServoTube 25 family (51.2 mm); the 38 family's value is an estimate"),
    K("ripple", "detent", float, 3.7, "N",
      "detent force amplitude, periodic in the pole pitch (pitch / 2), independent of the current",
      0.0, 1e4, source="estimate: 1 % of the peak force (ironless tubular motors quote "
                       "cogging below about 1 %)"),
    K("ripple", "thrust", float, 0.02, "-",
      "thrust ripple as a fraction of the motor force, at the sixth electrical harmonic "
      "(pitch / 6)", 0.0, 0.5,
      source="estimate: 1-3 % is typical of sinusoidally commutated ironless linear motors"),
    K("ripple", "offset", float, 0.0, "m", "stroke position of a magnet pole", -10.0, 10.0,
      source="choice"),
    # --- load cell and rod ------------------------------------------------------------------
    K("loadcell", "enabled", bool, False, "-",
      "compliant load cell: the moving mass on the load cell's spring (plant/loadcell.py); "
      "false: rigid", source="choice: off by default - at the estimated stiffness it moves e2 by "
                            "less than 0.1 N rms and costs about 40 % more run time "
                            "(docs/calibration.md)"),
    K("loadcell", "stiffness", float, 1.0e7, "N/m",
      "load-cell stiffness", 0.0, 1e12, lo_open=True,
      source="estimate: strain-gauge load cells of about 1 kN deflect about 0.1 mm at full scale"),
    K("loadcell", "damping", float, 0.05, "-",
      "damping ratio of the moving mass on the load cell", 0.0, 10.0, lo_open=True,
      source="estimate: lightly damped steel flexure"),
    # --- true friction ----------------------------------------------------------------------
    K("friction", "model", str, "lugre", "-", "true rig friction model",
      choices=("coulomb", "coulomb-viscous", "stribeck", "lugre", "none", "gms", "elastoplastic"),
      source="choice (gms: Al-Bender, Lampaert & Swevers 2005, IEEE TAC 50(11); elastoplastic: "
             "Dupont, Hayward, Armstrong & Altpeter 2002, IEEE TAC 47(5); plant/friction.py)"),
    K("friction", "coulomb", float, 11.25, "N",
      "Coulomb level F_c; 2 F_c = 22.5 N = 0.15 V of command (paper section 4)", 0.0, 1e4, source="paper"),
    K("friction", "static", float, 16.0, "N", "static level F_s of the Stribeck curve (estimate)",
      0.0, 1e4, source="estimate"),
    K("friction", "stribeck_velocity", float, 0.01, "m/s", "Stribeck velocity v_s (estimate)",
      0.0, 10.0, lo_open=True, source="estimate"),
    K("friction", "viscous", float, 10.0, "N s/m", "viscous coefficient sigma_2 (estimate)",
      0.0, 1e5, source="estimate"),
    K("friction", "stiffness", float, 3.0e5, "N/m",
      "LuGre bristle stiffness sigma_0 (docs/calibration.md)",
      0.0, 1e12, lo_open=True,
      source="calibrated on no-compensation behaviour: |e2| reaches 4 N about 4 ms after the "
             "spike starts (section 5.2)"),
    K("friction", "bristle_damping", float, 100.0, "N s/m",
      "LuGre bristle damping sigma_1 (estimate)", 0.0, 1e8, source="estimate"),
    K("friction", "breakaway", float, 0.7, "-",
      "elasto-plastic model: break-away deflection z_ba as a fraction beta of F_c / sigma_0 "
      "(below it the bristle is purely elastic)", 0.0, 0.99, lo_open=True,
      source="estimate (Dupont et al. 2002 require 0 < z_ba < z_max)"),
    K("friction", "gms_elements", int, 10, "-",
      "GMS model: number of Maxwell-slip elements N (the lengths of friction.gms_weights and "
      "friction.gms_stiffness when they are given)", 1, 100,
      source="choice (Al-Bender et al. 2005 fit a few to tens of elements)"),
    K("friction", "gms_weights", list, (), "-",
      "GMS model: element weights alpha_i, normalised to sum 1 (alpha_i g(v) is element i's "
      "slip force); empty: alpha_i proportional to i", hi=100,
      source="rule: with equal stiffnesses the elements break away at evenly spaced "
             "displacements up to about 2 F_s / sigma_0"),
    K("friction", "gms_stiffness", list, (), "-",
      "GMS model: element stiffnesses as fractions of friction.stiffness (normalised to sum 1: "
      "sigma_0 is the virgin curve's slope at rest); empty: equal", hi=100,
      source="rule: equal stiffnesses"),
    K("friction", "gms_attraction", float, 1.0e4, "N/s",
      "GMS model: attraction parameter C, the rate at which a slipping element's force is drawn "
      "to alpha_i g(v)", 0.0, 1e12, lo_open=True,
      source="estimate: a slipping element settles within g / C, about 1-2 ms"),
    K("friction", "harmonic_amplitude", list, (), "-",
      "levels F_c, F_s times 1 + sum a_j sin(2 pi x / lambda_j + phi_j) along the stroke x: the "
      "relative amplitudes a_j (sum of abs(a_j) below 1); empty: none", hi=32, source="choice"),
    K("friction", "harmonic_wavelength", list, (), "m",
      "the harmonics' wavelengths lambda_j (positive, one per friction.harmonic_amplitude)",
      hi=32, source="choice"),
    K("friction", "harmonic_phase", list, (), "rad",
      "the harmonics' phases phi_j (one per friction.harmonic_amplitude)", hi=32,
      source="choice"),
    K("friction", "table_position", list, (), "m",
      "levels F_c, F_s times a table along the stroke: its positions (strictly increasing, at "
      "least two), the multiplier interpolated linearly between them and held beyond the ends; "
      "empty: none", hi=1000, source="choice"),
    K("friction", "table_multiplier", list, (), "-",
      "the table's multipliers (>= 0, one per friction.table_position)", hi=1000,
      source="choice"),
    K("friction", "asymmetry", float, 1.0, "-",
      "levels F_c, F_s for negative velocity as a fraction of those for positive velocity "
      "(1: symmetric)", 0.0, 10.0, lo_open=True, source="choice"),
    K("friction", "thermal_coefficient", float, 0.0, "1/K",
      "slow drift: levels times 1 + kappa theta, theta the contact's temperature rise, "
      "tau dtheta/dt = -theta + R abs(F_f v); kappa per kelvin (negative: friction falls as "
      "the contact warms); 0: off", -1.0, 1.0,
      source="choice (estimate of a size: grease-lubricated contacts lose of the order of "
             "1 %/K)"),
    K("friction", "thermal_time_constant", float, 60.0, "s",
      "slow drift: the thermal time constant tau", 0.0, 1e6, lo_open=True, source="estimate"),
    K("friction", "thermal_resistance", float, 2.0, "K/W",
      "slow drift: the thermal resistance R, the steady temperature rise per watt dissipated",
      0.0, 1e4, source="estimate"),
    K("friction", "drift_rate", float, 0.0, "1/s",
      "slow drift: levels times 1 + rho t over the run's time t (a prescribed ramp; with the "
      "thermal drift, 1 + kappa theta + rho t, never below 0); 0: off", -1.0, 1.0,
      source="choice"),
    # --- hydraulic actuator -----------------------------------------------------------------
    K("actuator", "ideal", bool, False, "-", "ideal actuator: stroke follows its demand exactly",
      source="choice"),
    K("actuator", "bandwidth", float, 20.0, "Hz",
      "closed-loop natural frequency of the position servo (estimate)", 0.0, 1e4, lo_open=True,
      source="estimate"),
    K("actuator", "damping", float, 0.7, "-", "closed-loop damping ratio (estimate)", 0.0, 10.0,
      lo_open=True, source="estimate"),
    K("actuator", "delay", float, 0.002, "s", "transport delay, rounded to whole samples "
      "(estimate)", 0.0, 1.0, source="estimate"),
    # --- sensors ----------------------------------------------------------------------------
    K("sensors", "force_noise", float, 2.0, "N",
      "load-cell noise, rms (docs/calibration.md)", 0.0, 1e4,
      source="calibrated on no-compensation behaviour: no-motion error within +-6 N "
             "(section 5.2, Fig. 8)"),
    K("sensors", "force_noise_bandwidth", float, 10.0, "Hz",
      "0: white load-cell noise; > 0: first-order coloured noise of that corner, same rms "
      "(docs/calibration.md)",
      0.0, 1e5, source="calibrated on compensated behaviour: 10 Hz chosen so that the detector "
                       "finds all sine spikes (section 6, Figs 12-13); that claim is not "
                       "independent"),
    K("sensors", "force_resolution", float, 0.05, "N", "load-cell ADC step, 0: none (estimate)", 0.0, 1e3,
      source="estimate"),
    K("sensors", "position_noise", float, 2e-6, "m", "stroke position sensor noise, rms (estimate)",
      0.0, 1.0, source="estimate"),
    K("sensors", "position_resolution", float, 1e-6, "m", "position sensor resolution, 0: none (estimate)",
      0.0, 1.0, source="estimate"),
    K("sensors", "velocity_cutoff", float, 20.0, "Hz",
      "rig's velocity estimate (measured feedback): filtered-derivative cutoff (estimate)", 0.0, 1e5,
      lo_open=True, source="estimate"),
    # --- force controller -------------------------------------------------------------------
    K("controller", "kp", float, 0.0005, "V/N",
      "proportional gain on e2 (docs/calibration.md)", 0.0, 100.0,
      source="estimate: small, as the paper's no-compensation spike shape implies"),
    K("controller", "ki", float, 1.0, "V/(N s)",
      "integral gain on e2 (docs/calibration.md)", 0.0, 1e5,
      source="calibrated on no-compensation behaviour: RMS(e1) 0.281 N (Table 1, first row)"),
    K("controller", "feedforward", float, 1.0, "-",
      "feedforward of z as a fraction of 1/(G_a K_f)", 0.0, 10.0, source="paper"),
    K("controller", "u_limit", float, 10.0, "V", "command voltage limit (analog +-10 V)",
      0.0, 1e3, lo_open=True, source="estimate"),
    K("controller", "delay", int, 1, "samples",
      "computation delay before the command is output (one sample, as a real-time loop has)",
      0, 100, source="estimate"),
    K("controller", "frozen_time", float, 0.0, "s",
      "frozen-sensor monitor: a load-cell or stroke reading repeated exactly for this long is "
      "invalid (the load cell then counts as missing, the compensator sees a faulty sample); "
      "0: off", 0.0, 10.0, source="design: off by default, a noisy sensor never repeats this long"),
    # --- injected faults ----------------------------------------------------------------------
    K("faults", "kind", str, "none", "-",
      "injected fault: none, load-cell-dropout (reads dropout_force), load-cell-nan, "
      "position-stuck (repeats its last reading), amplifier-saturation (current limit falls)",
      choices=("none", "load-cell-dropout", "load-cell-nan", "position-stuck",
               "amplifier-saturation"), source="choice"),
    K("faults", "start", float, 10.0, "s", "when the first fault begins", 0.0, 1e6,
      source="choice"),
    K("faults", "duration", float, 0.1, "s", "how long each fault lasts", 0.0, 3600.0,
      source="choice"),
    K("faults", "repeat", float, 0.0, "s", "0: one fault; > 0: a fault every this many seconds",
      0.0, 1e6, source="choice"),
    K("faults", "dropout_force", float, 0.0, "N", "what a dropped load-cell sample reads",
      -1e5, 1e5, source="choice"),
    K("faults", "saturation", float, 0.02, "-",
      "amplifier-saturation: the current limit during the fault, as a fraction of "
      "motor.current_limit (0.02: 0.2 A, 7 N, below the road run's peak demand)", 0.0, 1.0,
      lo_open=True, source="choice"),
)

_KIND = next(k for k in _compensators.COMMON_KEYS if k.name == "kind")
_AFTER_MODEL = next(i for i, k in enumerate(_CORE) if k.section == "motor")
SCHEMA: tuple[Key, ...] = (
    *_CORE[:_AFTER_MODEL],
    *_structure.KEYS,   # [structure], declared by milrig.models.structure, after [model]
    *_CORE[_AFTER_MODEL:],
    *(dataclasses.replace(k, choices=(*_KIND.choices, *_compensators.SIMULATION_ONLY),
                          doc=k.doc + "; simulation-only references: "
                          + ", ".join(_compensators.SIMULATION_ONLY))
      if k is _KIND else k for k in _compensators.COMMON_KEYS),
    *_compensators.table_keys(),
    *_compensators.SIMULATION_ONLY_KEYS,
)

ALIASES: dict[str, str] = {f"compensator.{n}": f"compensator.{t}.{k}"
                           for n, (t, k) in _compensators.ALIASES.items()}

SECTIONS: tuple[str, ...] = tuple(dict.fromkeys(k.section for k in SCHEMA))
_BY_PATH = {k.path: k for k in SCHEMA}


def _suggest(path: str) -> str:
    """A "did you mean" for a mistyped key or table: the closest full key, short name or
    table."""
    return suggest(path, [*_BY_PATH, *ALIASES, *SECTIONS])


def _children(section: str) -> list[str]:
    depth = section.count(".") + 1
    return [s for s in SECTIONS if s.startswith(section + ".") and s.count(".") == depth]


def _class_name(section: str) -> str:
    return "".join(p.capitalize() for p in section.split(".")) + "Section"


def _make_class(section: str):
    keys = [k for k in SCHEMA if k.section == section]
    cls = table_class(_class_name(section), keys, [c.rsplit(".", 1)[1] for c in _children(section)],
                      module=__name__)
    globals()[cls.__name__] = cls  # a real home in this module, so configs pickle
    return cls


_CLASSES = {s: _make_class(s) for s in SECTIONS}
_TOP = tuple(s for s in SECTIONS if "." not in s)
# looked up once (a sweep builds thousands of configs)
_KEYS_OF = {s: tuple(k for k in SCHEMA if k.section == s) for s in SECTIONS}
_CHILDREN = {s: tuple((c, c.rsplit(".", 1)[1]) for c in _children(s)) for s in SECTIONS}
_ATTRS = {k.path: (*k.section.split("."), attr(k.name)) for k in SCHEMA}
Config = table_class("Config", (), _TOP, module=__name__)


def canonical(path: str) -> str:
    """The full name of a key given by its full or short name (:data:`ALIASES`)."""
    return ALIASES.get(path, path)


def _parse_override(text: str) -> tuple[str, Any]:
    """``(key as typed, value)`` of one ``section.key=value`` override."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: expected section.key=value")
    path, raw = (part.strip() for part in text.split("=", 1))
    if not path:
        raise ConfigError(f"--set {text!r}: no key before '=' (expected section.key=value)")
    if path in SECTIONS:
        raise ConfigError(f"--set {text!r}: {path} is a table, not a key; set its keys one by "
                          f"one (--set {path}.KEY=VALUE)")
    if canonical(path) not in _BY_PATH:
        raise ConfigError(f"{path}: unknown key{_suggest(path)}")
    return path, parse_value(raw)


def _put(values: dict[str, Any], path: str, value: Any) -> None:
    """Set key ``path`` (a short name or the full one), replacing any earlier value of it."""
    canon = canonical(path)
    for k in [k for k in values if canonical(k) == canon]:
        del values[k]
    values[path] = value


def _put_layer(values: dict[str, Any], items: Mapping[str, Any]) -> None:
    """Set the keys of one layer (a config file, a dict, the --set options together) over the
    earlier ones in ``values``. A kind alias (``compensator.kind = "complete-2step"``,
    :data:`milrig.control.registry.KIND_ALIASES`), given in this layer or an earlier one, sets
    its keys here: an earlier layer's value of them is replaced, one of this layer's that
    differs is refused, naming both keys. The alias itself stays until :func:`build`."""
    for key, value in items.items():
        _put(values, key, value)
    canon = {canonical(k): v for k, v in values.items()}
    resolved = _compensators.resolve_kind(canon, {canonical(k): v for k, v in items.items()})
    if resolved is not canon:
        for path in _compensators.KIND_ALIASES[canon["compensator.kind"]][1]:
            _put(values, f"compensator.{path}", resolved[f"compensator.{path}"])


def _check_consistency(c) -> None:
    nyq = c.sim.rate / 2.0
    if c.road.f_min >= c.road.f_max:
        raise ConfigError("road.f_min: must be below road.f_max")
    if c.road.f_max >= nyq:
        raise ConfigError(f"road.f_max: must be below half of sim.rate ({nyq:g} Hz)")
    if c.scenario.frequency >= nyq:
        raise ConfigError(f"scenario.frequency: must be below half of sim.rate ({nyq:g} Hz)")
    if c.sensors.velocity_cutoff >= nyq:
        raise ConfigError(f"sensors.velocity_cutoff: must be below half of sim.rate ({nyq:g} Hz)")
    if c.sensors.force_noise_bandwidth >= nyq:
        raise ConfigError(f"sensors.force_noise_bandwidth: must be below {nyq:g} Hz")
    if c.loadcell.enabled and c.motor.moving_mass <= 0.0:
        raise ConfigError("loadcell.enabled: a compliant load cell needs motor.moving_mass > 0")
    if c.friction.static < c.friction.coulomb:
        raise ConfigError("friction.static: must be >= friction.coulomb")
    _check_friction(c.friction)
    dv, df = c.model.damper_velocity, c.model.damper_force
    if len(dv) != len(df):
        raise ConfigError("model.damper_force: must have as many entries as model.damper_velocity")
    if len(dv) == 1:
        raise ConfigError("model.damper_velocity: a table needs at least two points")
    if any(b <= a for a, b in zip(dv, dv[1:], strict=False)):
        raise ConfigError("model.damper_velocity: must be strictly increasing")
    _structure.check(c.structure, c.model, c.sim.rate, c.model.gravity)
    if c.scenario.kind == "road":
        _check_model_stable(c)
    if c.faults.repeat > 0.0 and c.faults.duration >= c.faults.repeat:
        raise ConfigError("faults.duration: must be shorter than faults.repeat")
    if c.sim.warmup >= c.sim.duration:
        raise ConfigError("sim.warmup: must be shorter than sim.duration")
    if int(round(c.sim.duration * c.sim.rate)) < 2:
        raise ConfigError(f"sim.duration: {c.sim.duration:g} s is fewer than 2 samples at "
                          f"sim.rate = {c.sim.rate:g} Hz")
    _compensators.check(c.compensator, c.sim.rate)


def _check_friction(f) -> None:
    """The friction tables: lists of matching lengths and sensible entries."""
    n = len(f.harmonic_amplitude)
    for name in ("harmonic_wavelength", "harmonic_phase"):
        if len(getattr(f, name)) != n:
            raise ConfigError(f"friction.{name}: must have as many entries as "
                              f"friction.harmonic_amplitude ({n})")
    if any(w <= 0.0 for w in f.harmonic_wavelength):
        raise ConfigError("friction.harmonic_wavelength: every wavelength must be > 0 m")
    if sum(abs(a) for a in f.harmonic_amplitude) >= 1.0:
        raise ConfigError("friction.harmonic_amplitude: the sum of abs(a_j) must be below 1 "
                          "(the levels would reach zero)")
    tx, tm = f.table_position, f.table_multiplier
    if len(tx) != len(tm):
        raise ConfigError("friction.table_multiplier: must have as many entries as "
                          "friction.table_position")
    if len(tx) == 1:
        raise ConfigError("friction.table_position: a table needs at least two points")
    if any(b <= a for a, b in zip(tx, tx[1:], strict=False)):
        raise ConfigError("friction.table_position: must be strictly increasing")
    if any(m < 0.0 for m in tm):
        raise ConfigError("friction.table_multiplier: multipliers must be >= 0")
    for name in ("gms_weights", "gms_stiffness"):
        values = getattr(f, name)
        if values and len(values) != f.gms_elements:
            raise ConfigError(f"friction.{name}: must have friction.gms_elements "
                              f"({f.gms_elements}) entries, got {len(values)}")
        if any(v <= 0.0 for v in values):
            raise ConfigError(f"friction.{name}: every entry must be > 0")


def _check_model_stable(c) -> None:
    """The emulated structure on its spring and damper, stepped once per control sample with
    the force held (models/structure.py), must not blow up: the coupled loop's discrete matrix
    (:func:`milrig.models.structure.closed_loop`) may grow a disturbance by at most 2x per
    second, i.e. its spectral radius rho may exceed 1 by at most ln 2 / sim.rate (an undamped
    spring on the rigid mass grows a little: 1.0035x per second at the default 25 kg, 350 N/m,
    1 kHz; strict rho < 1 would refuse it). A mass too light, a spring too stiff or a damper
    too hard for sim.rate gave a non-finite RMS(e1). A tabulated damper counts with its
    steepest slope. The analysis is the structure model's
    (:func:`milrig.models.structure.growth_per_second`); the judgement and its words are here."""
    per_second = _structure.growth_per_second(c.structure, c.model, c.sim.rate)
    if per_second > 2.0:
        k, damping = c.model.stiffness, _structure.suspension_damping(c.model)
        what = (f"model.mass: {c.model.mass:g} kg" if c.structure.kind == "rigid" else
                f"structure.kind: the {c.structure.kind} structure (model.mass = "
                f"{c.model.mass:g} kg)")
        raise ConfigError(
            f"{what} on model.stiffness = {k:g} N/m and a damping of {damping:g} "
            f"N s/m is numerically unstable at sim.rate = {c.sim.rate:g} Hz (the emulated "
            f"suspension grows {per_second:.3g}x per second); raise model.mass or sim.rate, or "
            "lower model.stiffness or the damping")


def _build_section(section: str, values: dict[str, Any]):
    fields = {attr(k.name): coerce(k, values.get(k.path, k.default)) for k in _KEYS_OF[section]}
    for child, name in _CHILDREN[section]:
        fields[name] = _build_section(child, values)
    return _CLASSES[section](**fields)


def build(values: dict[str, Any], given: Mapping[str, Any] | None = None) -> Any:
    """Make a validated :data:`Config` from ``{"section.key": value}`` (missing -> default).

    Keys may be given by their short names (:data:`ALIASES`); an error then names the key as it
    was given, with its full name. A kind alias (``compensator.kind = "complete-2step"``) is
    resolved into its kind and the keys it sets; ``given``, the keys given together with it
    (default: all of ``values``), may not set those to other values (the rest are replaced).
    """
    typed = {canonical(k): k for k in values}
    canon = {canonical(k): v for k, v in values.items()}
    unknown = [typed[k] for k in canon if k not in _BY_PATH]
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown key{_suggest(unknown[0])}")
    canon = _compensators.resolve_kind(
        canon, None if given is None else {canonical(k): v for k, v in given.items()})
    try:
        cfg = Config(**{s: _build_section(s, canon) for s in _TOP})
        _check_consistency(cfg)
    except ConfigError as exc:
        msg = str(exc)
        for full, given in typed.items():
            if given != full and full in msg:
                msg = msg.replace(full, f"{given} ({full})", 1)
        if msg != str(exc):
            raise ConfigError(msg) from None
        raise
    return cfg


def flatten_toml(doc: dict[str, Any], origin: str = "config") -> dict[str, Any]:
    """``{"sim": {"seed": 1}}`` -> ``{"sim.seed": 1}``, rejecting unknown sections and keys
    (the error says which name was probably meant)."""
    flat: dict[str, Any] = {}

    def walk(prefix: str, table: dict[str, Any]) -> None:
        for name, value in table.items():
            path = f"{prefix}.{name}"
            if path in SECTIONS:
                if not isinstance(value, dict):
                    raise ConfigError(f"{path}: must be a table in {origin}")
                walk(path, value)
                continue
            canon = canonical(path)
            if canon not in _BY_PATH:
                raise ConfigError(f"{path}: unknown key in {origin}{_suggest(path)}")
            if any(canonical(k) == canon for k in flat):
                raise ConfigError(f"{canon}: given twice in {origin} (once by its short name)")
            flat[path] = value

    for section, table in doc.items():
        if section not in _TOP:
            raise ConfigError(f"{section}: unknown section in {origin}{_suggest(section)}")
        if not isinstance(table, dict):
            raise ConfigError(f"{section}: must be a table in {origin}")
        walk(section, table)
    return flat


def presets() -> dict[str, Path]:
    """The configs shipped with milrig, by name (``paper``: the paper's set-up)."""
    from importlib import resources

    folder = resources.files("milrig") / "data"
    try:
        return {Path(e.name).stem: Path(str(e)) for e in folder.iterdir() if e.name.endswith(".toml")}
    except (FileNotFoundError, NotADirectoryError):
        return {}


def resolve(path: str | Path) -> Path:
    """``path`` itself, or - if there is no such file and it is a bare name - the preset of that
    name (``paper`` or ``paper.toml``), so presets load from any folder."""
    p = Path(path)
    if os.path.exists(p) or p.parent != Path("."):  # False for a name too long, too
        return p
    return presets().get(p.stem if p.suffix == ".toml" else p.name, p)


def load(path: str | Path | Mapping | list | tuple | None = None,
         overrides: list[str] | tuple[str, ...] = (), settings: Mapping | None = None,
         origin: str = "settings") -> Any:
    """Read a TOML file (or the defaults), apply ``section.key=value`` overrides, validate.

    ``path`` may name a shipped preset (``"paper"``, see :func:`presets`), or be a list of files
    read in order, each key of a later file replacing the same key of an earlier one (a rig's
    config, then a compensator table such as ``milrig identify`` writes). From Python, an item
    may also be a config object (every key of it) or a dict (:func:`flatten_mapping`).
    ``settings``, a dict of the same form, is applied after them and before ``overrides``;
    its mistakes are named as in ``origin``.
    """
    paths = [] if path is None else list(path) if isinstance(path, list | tuple) else [path]
    values: dict[str, Any] = {}
    for one in paths:
        if isinstance(one, Config):
            items = to_flat(one)
        elif isinstance(one, Mapping):
            items = flatten_mapping(one, "the config dict")
        else:
            one = resolve(one)
            items = flatten_toml(read_toml(one), str(one))
        _put_layer(values, items)
    _put_layer(values, flatten_mapping(settings or {}, origin))
    _put_layer(values, _overrides(overrides))
    return build(values, given={})   # each layer's kind alias was checked as it came


def _overrides(overrides) -> dict[str, Any]:
    """``section.key=value`` overrides as one layer (a key set twice: the later value)."""
    items: dict[str, Any] = {}
    for text in overrides:
        _put(items, *_parse_override(text))
    return items


def given_keys(path: str | Path | list | tuple | None = None,
               overrides: list[str] | tuple[str, ...] = ()) -> set[str]:
    """The full names of the keys that the config files ``path`` and the ``overrides`` set (not
    the defaults): e.g. whether ``sim.rate`` was given at all."""
    paths = [] if path is None else list(path) if isinstance(path, list | tuple) else [path]
    keys = set()
    for one in paths:
        if not isinstance(one, Mapping | Config):
            one = resolve(one)
            keys |= {canonical(k) for k in flatten_toml(read_toml(one), str(one))}
    keys |= {canonical(k) for k in _overrides(overrides)}
    return keys


def flatten_mapping(doc: Mapping, origin: str = "the config dict") -> dict[str, Any]:
    """A config given in Python as ``{"section.key": value}``: tables by name, nested as in
    TOML (``{"sim": {"duration": 5}}``, ``{"compensator.paper": {"steps": 2}}``), and keys by
    their dotted names (``{"sim.duration": 5}``, short names too), later entries replacing
    earlier ones. A name that is no table or key is refused with the name probably meant
    (``sim.durration: unknown key in ORIGIN; did you mean sim.duration?``)."""
    if not isinstance(doc, Mapping):
        raise ConfigError(f"{origin}: expected a dict of tables and keys, got {type(doc).__name__}")
    flat: dict[str, Any] = {}
    for name, value in doc.items():
        if not isinstance(name, str):
            raise ConfigError(f"{name!r}: a table or key name is a string, in {origin}")
        parts = name.split(".")
        if parts[0] not in _TOP:
            what = "key" if len(parts) > 1 else "table"
            raise ConfigError(f"{name}: unknown {what} in {origin}{_suggest(name)}")
        nested = plain(value)
        for part in reversed(parts[1:]):
            nested = {part: nested}
        for key, v in flatten_toml({parts[0]: nested}, origin).items():
            _put(flat, key, v)
    return flat


MAX_TOML_BYTES = 16 << 20   # a config or sweep spec is a few kB; more is not one


def read_text(path: str | Path, what: str = "config") -> str:
    """The UTF-8 text of a config (or sweep spec) file; ConfigError naming the file if it is a
    folder, not a regular file (a FIFO, a device), empty, too large, unreadable or not UTF-8."""
    p = Path(path)
    try:
        if os.path.isdir(p):
            raise ConfigError(f"{p}: is a folder, not a {what} file")
        raw, size = _inputs.read_head(p, MAX_TOML_BYTES + 1)
    except _inputs.NotRegularFile:
        raise ConfigError(f"{p}: is not a regular file (a pipe or a device), not a "
                          f"{what} file") from None
    except OSError as exc:
        hint = ""
        if isinstance(exc, FileNotFoundError) and what == "config":
            names = sorted(presets())
            hint = f"; presets by name: {', '.join(names)}" if names else ""
            guess = suggest(str(path), names)   # ' (did you mean 'paper'?)'
            hint += f"; {guess.strip()[1:-1]}" if guess else ""
        raise ConfigError(f"{p}: cannot read {what} ({exc.strerror or exc}{hint})") from None
    if max(size, len(raw)) > MAX_TOML_BYTES:
        raise ConfigError(f"{p}: {max(size, len(raw)):,} bytes, too large for a {what} file "
                          f"(at most {MAX_TOML_BYTES >> 20} MiB)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML (not UTF-8 text: byte {exc.start})") from None
    if not text.strip():
        raise ConfigError(f"{p}: is empty, not a {what} (for the defaults, give no --config)"
                          if what == "config" else f"{p}: is empty, not a {what}")
    return text


def parse_toml(text: str, origin: str, what: str = "not valid TOML") -> dict[str, Any]:
    """TOML text as a dict; ConfigError ``origin: what (why)`` if it is not TOML (or nests too
    deeply, or holds an integer of thousands of digits, which Python refuses to convert)."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        why = str(exc)
    except RecursionError:
        why = "arrays or tables nested too deeply"
    except ValueError as exc:   # e.g. an integer beyond Python's 4300-digit conversion limit
        why = ("an integer of thousands of digits" if "digits" in str(exc)
               else " ".join(str(exc).split())[:120])
    raise ConfigError(f"{origin}: {what} ({why})")


def read_toml(path: str | Path) -> dict[str, Any]:
    """A TOML file as a dict; ConfigError naming the file if it cannot be read or parsed."""
    return parse_toml(read_text(path), str(Path(path)))


def from_toml_text(text: str, origin: str) -> Any:
    """A config from TOML text (e.g. embedded in a trace file); errors name ``origin``."""
    return build(flatten_toml(parse_toml(text, origin, "embedded config is not valid TOML"),
                              origin))


def apply_overrides(cfg, overrides: list[str] | tuple[str, ...]) -> Any:
    """``cfg`` with ``section.key=value`` overrides applied (validated like ``--set``)."""
    values = to_flat(cfg)
    _put_layer(values, _overrides(overrides))
    return build(values, given={})


def _get(cfg, path: str) -> Any:
    obj = cfg
    for name in _ATTRS[path]:
        obj = getattr(obj, name)
    return obj


def to_flat(cfg) -> dict[str, Any]:
    """The config as ``{"section.key": value}`` (lists for arrays), e.g. for JSON output."""
    out = {}
    for k in SCHEMA:
        v = _get(cfg, k.path)
        out[k.path] = list(v) if isinstance(v, tuple) else v
    return out


def replace(cfg, **changes: Any) -> Any:
    """A copy of ``cfg`` with ``{"section.key": value}``-style changes (keys use '__' for '.')."""
    values, layer = to_flat(cfg), {}
    for k, v in changes.items():
        path = k.replace("__", ".")
        if canonical(path) not in _BY_PATH:
            raise ConfigError(f"{path}: unknown key{_suggest(path)}")
        _put(layer, path, v)
    _put_layer(values, layer)
    return build(values, given={})


def to_toml(cfg) -> str:
    """Serialise a config to TOML (every key written out)."""
    flat = to_flat(cfg)
    lines = []
    for s in SECTIONS:
        lines.append(f"[{s}]")
        lines += [f"{k.name} = {format_value(flat[k.path])}" for k in _KEYS_OF[s]]
        lines.append("")
    return "\n".join(lines)
