"""``milrig identify --plant``: the simulated plant fitted to a rig's log.

From an :class:`~milrig.identification.identify.Identification` (drive gain and lag, controller,
steady-state friction), this fits the rest of milrig's plant so that the user can predict, in
closed loop, what compensation will do on their rig before running it there:

* **drive** (``[motor]``, ``[controller]``): amplifier_gain = K / K_f (K_f the config's force
  constant, or the fit of x on the logged current), a pole-zero-cancelling current loop whose
  bandwidth f_c = 1 / (2 pi tau) gives the identified lag tau (current_kp = L 2 pi f_c,
  current_ki = R 2 pi f_c), controller.delay = d - 1 (the drive's whole-sample delay d counts
  the computation delay and the zero-order hold), the PI gains and the feedforward
  K_ff K_f G_a as fitted;
* **friction** (``[friction]``, LuGre): F_c, F_s, v_s and the viscous term from the drive fit
  (where the log supports a direction asymmetry r, :func:`.facts.levels`,
  ``friction.asymmetry`` = r and the levels those for v > 0, 2 / (1 + r) x the drive fit's,
  which are the mean of the two directions');
  the bristle stiffness sigma_0 by matching the median friction spike of the fitted plant,
  run over the log's own motion and demand, to the log's (scipy.optimize, on log sigma_0);
* **noise** (``[sensors]``): the load-cell noise at rest, x - K G(u) less its mean, fitted as
  the first-order (AR(1)) process milrig simulates: rms and corner -ln(phi) rate / (2 pi);
* **actuator lag** (``[actuator]``): the lag delta of the measured stroke behind the motion the
  demand was computed from, by fitting z[k] = k p(t_k + delta) + c v(t_k + delta) + z_0 (the
  paper's force-only MIL feeds the structure model's commanded motion to the suspension
  model); delta = delay + 2 zeta / w_a sets the servo bandwidth at the config's damping and
  delay. k and c are reported as a check against the user's suspension model.

The plant runs over the log by :func:`replay_plant`, which is the rig's own loop
(:func:`milrig.sim.rig.run_chunk`, no copy of it) on params from :func:`replay_params`:

* the actuator is the log's motion prescribed (:class:`milrig.plant.actuator.PrescribedParams`:
  the smoothed stroke and its velocity of :func:`.identify.motion`, per substep v linear over
  the sample at the substep's end, y linear at mid-substep, the acceleration held over the
  sample); the actuator imposes the motion, so the force does not disturb it;
* the demand z is the log's, sample by sample (the ``REPLAY`` scenario, ``Inputs.z_pre``);
* the stroke observed is the logged one as it is (no second position sensor: its noise and
  resolution are off), the load cell is the config's sensor (resolution) with noise of the
  fitted spectrum (``seed``), no fault is injected, the compensator is armed after the log's
  warm-up and no simulation-only reference runs;
* everything else is the rig's as configured: the force controller, the drive's delay line,
  current loop, friction, ripple and load-cell model, the real-time computer's input checks.

The fit quality - RMS(e2) without compensation and the median spike, fitted plant against
log - is reported, and the identified compensator is run on the fitted plant as a second
prediction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage, optimize

from .._jit import kernel_array
from ..control import registry
from . import identify as idf

SIGMA0_BOUNDS = (1e3, 1e8)   # N/m, search range of the bristle stiffness
SPIKE_FIT_SPAN = (-0.01, 0.12)  # s around the reversals compared: the spike and its recovery
SCALE_BOUNDS = (0.5, 2.0)       # the drive-gain scale searched
MIN_TAU = 2e-4                  # s, the shortest current-loop time constant tried
_SECTION_ORDER = ("sim", "motor", "controller", "friction", "ripple", "sensors", "actuator")
LAG_GRID = np.arange(0.0, 0.05, 0.0005)  # s, the actuator lag searched
NOISE_SEED = 12345


def replay_params(cfg, ident: idf.Identification, table: dict | None = None):
    """The rig's params, initial state and inputs that replay the log of ``ident`` on the plant
    of ``cfg`` (module docstring): ``(RigParams, RigState, Inputs)``, for
    :func:`milrig.sim.rig.run_chunk`; the compensator of ``table`` (a ``[compensator]``
    mapping) or none. The load-cell noise is set apart (:func:`replay_plant`)."""
    from ..plant import actuator
    from ..sim import build, references, rig

    p = build.rig_params(cfg)
    m = ident.motion
    z = kernel_array(ident.signals["z"])
    n = z.size
    comp = registry.from_table(table or {"kind": "none"}, cfg.sim.rate, origin="plant fit")
    motion = actuator.prescribed(m.p, m.v, cfg.sim.rate)
    p = p._replace(scenario=rig.REPLAY, act=motion, act_delay=0, comp=comp,
                   ref=references.NoReference(), k_start=int(round(ident.warmup * cfg.sim.rate)),
                   # the logged stroke is a measurement already: observed as it is
                   sens=p.sens._replace(position_resolution=0.0))
    s0 = build.initial_state(p)._replace(act=actuator.prescribed_state(motion))
    zeros = np.zeros(n)
    inp = rig.Inputs(xg=zeros, vg=zeros, r_pre=zeros, n_force=zeros, n_pos=zeros,
                     oracle=np.zeros(n, np.int64), fault=np.zeros(n, np.int8), z_pre=z)
    return p, s0, inp


def replay_plant(cfg, ident: idf.Identification, table: dict | None = None,
                 seed: int = NOISE_SEED) -> np.ndarray:
    """e2 of the plant of ``cfg`` over the log's motion and demand, run by the rig's own loop
    (:func:`replay_params`); with the compensator of ``table`` (a ``[compensator]`` mapping)
    or none, and load-cell noise of ``cfg``'s spectrum from ``seed``."""
    from ..sim import inputs, run

    p, s0, inp = replay_params(cfg, ident, table)
    se = cfg.sensors
    noise = inputs.load_cell_noise(np.random.default_rng(seed), inp.z_pre.size, se.force_noise,
                                   se.force_noise_bandwidth, cfg.sim.rate)
    _, tr = run.run_chunks(p, s0, inp._replace(n_force=noise))
    return tr.e2


def noise_at_rest(ident: idf.Identification) -> tuple[float, float]:
    """(rms, corner Hz) of the load-cell noise at rest, as an AR(1) process (0 Hz: white)."""
    d, m, rate = ident.drive, ident.motion, ident.rate
    r = ident.signals["x"] - d.gain * idf.lagged(ident.signals["u"], d.delay, d.tau, rate)
    labels, _ = ndimage.label(m.rest)
    parts = [r[sl] - np.mean(r[sl]) for (sl,) in ndimage.find_objects(labels)]
    num = sum(float(np.dot(q[1:], q[:-1])) for q in parts)
    den = sum(float(np.dot(q[:-1], q[:-1])) for q in parts)
    phi = num / den if den > 0 else 0.0
    rms = float(np.sqrt(np.mean(np.concatenate(parts) ** 2)))
    corner = -math.log(phi) * rate / (2.0 * math.pi) if 0.0 < phi < 1.0 else 0.0
    if corner >= 0.5 * rate / 2.0:  # as fast as the samples: white
        corner = 0.0
    return rms, corner


def actuator_lag(ident: idf.Identification) -> tuple[float, float, float, float]:
    """(lag s, k N/m, c N s/m, R^2): z = -(k p + c v) + z_0 against the measured stroke and
    velocity, shifted by the lag."""
    m, z, rate = ident.motion, ident.signals["z"], ident.rate
    moving = ~m.rest
    best = None
    for lag in LAG_GRID:
        sh = int(round(lag * rate))
        if sh >= z.size // 2:
            break
        p = m.p[sh:]
        v = m.v[sh:]
        zz = z[:z.size - sh]
        keep = moving[:z.size - sh]
        A = np.column_stack((p[keep], v[keep], np.ones(int(keep.sum()))))
        theta, res, *_ = np.linalg.lstsq(A, zz[keep], rcond=None)
        r = zz[keep] - A @ theta
        sse = float(np.sum(r * r))
        if best is None or sse < best[0]:
            tot = float(np.sum((zz[keep] - zz[keep].mean()) ** 2))
            best = (sse, sh / rate, -float(theta[0]), -float(theta[1]),
                    1.0 - sse / tot if tot > 0 else 0.0)
    return best[1], best[2], best[3], best[4]


def _drive_values(values: dict, base, delay: int, tau: float) -> None:
    """The current loop of time constant ``tau`` (a pole-zero-cancelling PI of bandwidth
    1 / (2 pi tau)) and the controller delay for a drive delay of ``delay`` samples."""
    w = 1.0 / tau
    values["motor.current_kp"] = base.motor.inductance * w
    values["motor.current_ki"] = base.motor.resistance * w
    values["controller.delay"] = max(0, delay - 1)


@dataclass
class PlantFit:
    values: dict                     # {"section.key": value} of the fitted plant
    reasons: dict                    # {"section.key": where it comes from}
    lag: np.ndarray                  # s
    log_spike: np.ndarray            # median oriented spike of the log
    sim_spike: np.ndarray            # of the fitted plant
    rms_e2_log: float
    rms_e2_sim: float
    spike_peak_log: float
    spike_peak_sim: float
    suspension: dict = field(default_factory=dict)
    predicted: dict = field(default_factory=dict)   # RMS(e2) of the fitted plant per compensator
    drive: dict = field(default_factory=dict)       # the drive as fitted on the spike: gain
    #   (N/V, the drive fit's K times the scale), delay (samples d) and tau (s)

    def summary(self) -> dict:
        return {"values": self.values, "rms_e2_log_n": self.rms_e2_log,
                "rms_e2_fitted_n": self.rms_e2_sim, "spike_peak_log_n": self.spike_peak_log,
                "spike_peak_fitted_n": self.spike_peak_sim, "suspension": self.suspension,
                "predicted_rms_e2_n": self.predicted}

    def toml(self, log_name: str) -> str:
        from ..schema import format_value

        lines = [f"# Plant fitted by milrig identify to {log_name}.",
                 "# A rig config of its own plant keys (and the log's control rate) only: put it after",
                 "# your rig's config",
                 "# (milrig run --config rig.toml --config plant.toml --config compensator.toml).",
                 f"# Fit: RMS(e2) {self.rms_e2_sim:.3g} N against {self.rms_e2_log:.3g} N in the "
                 f"log; median spike peak {self.spike_peak_sim:.3g} N against "
                 f"{self.spike_peak_log:.3g} N."]
        section = None
        for key, value in self.values.items():
            sec, name = key.rsplit(".", 1)
            if sec != section:
                lines += ["", f"[{sec}]"]
                section = sec
            lines.append(f"{name} = {format_value(value)}  # {self.reasons.get(key, '')}")
        return "\n".join(lines) + "\n"

    def markdown(self, out_dir: Path) -> str:
        from . import figures as identify_figures

        identify_figures.plant_fit(self.lag, self.log_spike, self.sim_spike,
                                   Path(out_dir) / "plant_fit.png",
                                   title="median spike: log against the fitted plant")
        rows = ["## The fitted plant (`plant.toml`)", "",
                "| key | value | from |", "|---|---|---|"]
        for key, value in self.values.items():
            why = self.reasons.get(key, "").replace("|", "\\|")
            rows.append(f"| `{key}` | `{value:.4g}` | {why} |" if isinstance(value, float) else
                        f"| `{key}` | `{value}` | {why} |")
        rows += ["", "| fit quality | log | fitted plant |", "|---|---|---|",
                 f"| RMS(e2), no compensation | {self.rms_e2_log:.3g} N | {self.rms_e2_sim:.3g} N |",
                 f"| median spike peak | {self.spike_peak_log:.3g} N | {self.spike_peak_sim:.3g} N |",
                 ""]
        if self.suspension:
            s = self.suspension
            rows += [f"Suspension model seen in the log: k = {s['stiffness']:.4g} N/m, "
                     f"c = {s['damping']:.4g} N s/m (R^2 = {s['r2']:.3f}, stroke "
                     f"{s['lag'] * 1e3:.3g} ms behind the demand's motion).", ""]
        if self.predicted:
            rows += ["| compensator on the fitted plant | RMS(e2) |", "|---|---|"]
            rows += [f"| {k} | {v:.3g} N |" for k, v in self.predicted.items()]
            rows.append("")
        rows += ["![plant fit](plant_fit.png)", "",
                 "*The median friction spike of the log and of the fitted plant over the same "
                 "motion and demand.*", ""]
        return "\n".join(rows)


def _median_spike(e2: np.ndarray, ident: idf.Identification) -> np.ndarray:
    _, rows, _ = idf.spike_ensemble(e2, ident.motion)
    return ident.spike_sign * np.median(rows, axis=0)


def _force_constant(ident: idf.Identification, base) -> tuple[float, str | None]:
    """K_f from the logged current (x + F_f against i in steady motion), else the config's."""
    if "current" not in ident.signals:
        return base.motor.force_constant, None
    keep = idf.steady_mask(ident.motion)
    a = np.column_stack((ident.signals["current"][keep], np.ones(int(keep.sum()))))
    theta = np.linalg.lstsq(a, (ident.signals["x"] + ident.friction_estimate())[keep],
                            rcond=None)[0]
    if theta[0] > 0:
        return float(theta[0]), "x + F_f against the logged current, steady motion"
    return base.motor.force_constant, None


def _gain_values(gain: float, kff: float, kf: float) -> dict:
    """The drive keys for a true force per volt ``gain`` (N/V) and the controller's feedforward
    gain ``kff`` (V/N): the nominal gain K_f G_a = 1 / K_ff that the feedforward inverts, and the
    gain error K K_ff - 1 of the drive against it (motor.gain_error), with
    controller.feedforward = 1; a gain error beyond the key's bounds is clipped and the rest
    put in the feedforward's fraction, which keeps K and K_ff (all that the loop sees)."""
    if not kff > 0:
        return {"motor.amplifier_gain": gain / kf, "motor.gain_error": 0.0,
                "controller.feedforward": 0.0}
    ge = min(max(gain * kff - 1.0, -GAIN_ERROR_BOUND), GAIN_ERROR_BOUND)
    return {"motor.amplifier_gain": gain / (kf * (1.0 + ge)), "motor.gain_error": ge,
            "controller.feedforward": kff * gain / (1.0 + ge)}


GAIN_ERROR_BOUND = 0.5   # the bounds of motor.gain_error


def _ripple_values(r) -> tuple[dict, dict, str]:
    """milrig's ripple keys from a fitted ripple, where each comes from, and what the plant
    cannot represent (its detent is the first harmonic and its thrust ripple has the detent's
    phase: sin(6 theta) with theta = 2 pi (y - y_0) / pitch)."""
    if r is None:
        return ({"ripple.enabled": False},
                {"ripple.enabled": "no position-periodic force pays for itself in the drive fit"},
                "")
    values = {"ripple.enabled": True, "ripple.pitch": r.pitch, "ripple.detent": r.detent_amplitude,
              "ripple.offset": r.offset, "ripple.thrust": 0.0}
    why = {"ripple.enabled": f"drive fit: the ripple's BIC drop {r.bic_drop:.4g}",
           "ripple.pitch": (f"drive fit (prediction-error profile; 95 % region "
                            f"{r.pitch_range[0] * 1e3:.4g}-{r.pitch_range[1] * 1e3:.4g} mm)"),
           "ripple.detent": "drive fit: amplitude of sin(2 theta)",
           "ripple.offset": "drive fit: phase of sin(2 theta)",
           "ripple.thrust": "not fitted (does not pay for itself by the BIC)"}
    notes = []
    if len(r.harmonics) > 1:
        amp = [math.hypot(*c) for c in r.detent[1:]]
        notes.append("detent harmonics " + ", ".join(f"{h}: {a:.3g} N" for h, a in
                                                      zip(r.harmonics[1:], amp, strict=True))
                     + " left out (the plant's detent is sin(2 theta) only)")
    if r.thrust:
        a, b = r.detent[0]
        c, d = r.thrust
        mismatch = (math.atan2(d, c) - 3.0 * math.atan2(b, a) + math.pi) % (2.0 * math.pi) - math.pi
        values["ripple.thrust"] = max(0.0, r.thrust_amplitude * math.cos(mismatch))
        why["ripple.thrust"] = (f"drive fit: {r.thrust_amplitude:.3g} of the drive force, its phase "
                                f"{math.degrees(mismatch):+.0f} deg from the detent's x 3 (the "
                                "plant's), projected")
        if abs(mismatch) > math.pi / 6:
            notes.append(f"the thrust ripple's phase is {math.degrees(mismatch):+.0f} deg from "
                         "the plant's (3 x the detent's)")
    return values, why, "; ".join(notes)


def _first_guess(ident: idf.Identification, base) -> tuple[dict, dict]:
    """The plant's keys straight from the identification, and where each comes from."""
    d, ctl = ident.drive, ident.controller
    kf, kf_why = _force_constant(ident, base)
    rms, corner = noise_at_rest(ident)
    values, why = {"sim.rate": ident.rate}, {"sim.rate": "the log's control rate"}
    if kf_why:
        values["motor.force_constant"], why["motor.force_constant"] = kf, kf_why
    values.update(_gain_values(d.gain, ctl.kff, kf))
    values.update({
        "controller.kp": max(0.0, ctl.kp), "controller.ki": max(0.0, ctl.ki),
        "friction.model": "lugre", "friction.coulomb": max(0.0, d.coulomb),
        "friction.static": max(d.static, d.coulomb, 0.0),
        "friction.stribeck_velocity": d.stribeck_velocity or base.friction.stribeck_velocity,
        "friction.viscous": max(0.0, d.viscous),
        "sensors.force_noise": rms, "sensors.force_noise_bandwidth": corner,
    })
    from .facts import levels_of

    lv = levels_of(ident)
    if lv.r_supported:
        # the plant's levels are those for v > 0 and r times them for v < 0; the drive fit's
        # are the mean of the two
        up = 2.0 / (1.0 + lv.r)
        values["friction.asymmetry"] = lv.r
        values["friction.coulomb"] *= up
        values["friction.static"] *= up
        why["friction.asymmetry"] = (f"F_- / F_+ from the drive fit's offset in motion "
                                     f"(sd {lv.r_sd:.2g}; identify_facts.levels)")
    rip, rip_why, rip_note = _ripple_values(d.ripple)
    values.update(rip)
    why.update(rip_why)
    if rip_note:
        why["ripple.enabled"] += f"; not in the plant: {rip_note}"
    _drive_values(values, base, d.delay, d.tau)
    why.update({
        "motor.amplifier_gain": (f"1 / (K_f K_ff), K_f = {kf:.4g} N/A: the nominal gain the "
                                 "feedforward inverts" if ctl.kff > 0 else
                                 f"K / K_f = {d.gain:.4g} N/V / {kf:.4g} N/A (no feedforward)"),
        "motor.gain_error": (f"K K_ff - 1: the drive's force per volt K = {d.gain:.4g} N/V "
                             f"(drive fit) against 1 / K_ff = {ident.nominal_gain:.4g} N/V"
                             if ctl.kff > 0 else "no feedforward: K is all in amplifier_gain"),
        "controller.kp": "fit of u on z, e2 and its integral",
        "controller.ki": "fit of u on z, e2 and its integral",
        "controller.feedforward": ("1: the feedforward is the inverse of the nominal gain"
                                   if ctl.kff > 0 else "none in the log"),
        "friction.model": "LuGre (milrig's default model)",
        "friction.coulomb": "drive fit, steady motion" + (
            ", the level for v > 0" if lv.r_supported else ""),
        "friction.static": "drive fit (Stribeck curve)" + (
            ", the level for v > 0" if lv.r_supported else ""),
        "friction.stribeck_velocity": ("drive fit (grid)" if d.stribeck_velocity else
                                       "no Stribeck term fitted: F_s = F_c, v_s kept"),
        "friction.viscous": "drive fit",
        "sensors.force_noise": "x - K G(u) at rest, rms",
        "sensors.force_noise_bandwidth": "AR(1) of x - K G(u) at rest: -ln(phi) rate / (2 pi)",
    })
    lag, _, _, r2 = actuator_lag(ident)
    act = base.actuator
    servo = lag - act.delay
    if servo > 0 and r2 > 0.9:
        values["actuator.bandwidth"] = float(2.0 * act.damping / servo / (2.0 * math.pi))
        why["actuator.bandwidth"] = (f"stroke lag {lag * 1e3:.3g} ms = delay {act.delay * 1e3:.3g} "
                                     f"ms + 2 zeta / w_a (zeta {act.damping:g})")
    return values, why


# The drive gain and the friction levels are well determined in ratio (dU = 2 F_c / K) but less
# in scale: the fit of the drive tells the gain apart from the ripple and from the split of its
# lag only weakly (docs/identify.md). The scale lam of the true gain K (the gain error), the
# friction levels and the detent (which the drive fit scales with K) is fitted with sigma_0 on
# the spike, whose decay and undershoot are the loop's response, of speed K K_i with K_i known.
SCALED = ("friction.coulomb", "friction.static", "friction.viscous", "ripple.detent")


def _scaled(values: dict, lam: float, gain: float, kff: float, kf: float) -> dict:
    """``values`` with the true gain ``lam gain`` and the SCALED keys times ``lam``."""
    out = dict(values)
    for key in SCALED:
        if key in out:
            out[key] = values[key] * lam
    out.update(_gain_values(lam * gain, kff, kf))
    return out


def plant_config(ident: idf.Identification, values: dict | None = None, base=None,
                 extra: dict | None = None):
    """The rig config of the plant keys ``values`` on ``base`` (default: milrig's defaults) at
    the log's rate, without compensation, then the flat keys ``extra``; ``values`` default: the
    plant straight from the identification (:func:`_first_guess`: sigma_0 and the gain's scale
    not fitted)."""
    from .. import config as config_mod

    base = config_mod.load() if base is None else base
    if values is None:
        values, _ = _first_guess(ident, base)
    return config_mod.build({**config_mod.to_flat(base), "sim.rate": ident.rate,
                             "compensator.kind": "none", **values, **(extra or {})})


def fit(ident: idf.Identification, base=None) -> PlantFit:
    """Fit milrig's plant to the log of ``ident`` (module docstring); ``base``: the config whose
    other keys (motor coil, sensors' resolution, ...) are kept (default: milrig's defaults)."""
    from .. import config as config_mod

    base = config_mod.load() if base is None else base
    rate, d, kff = ident.rate, ident.drive, ident.controller.kff
    values, why = _first_guess(ident, base)
    kf = values.get("motor.force_constant", base.motor.force_constant)

    def cfg_of(vals: dict):
        return plant_config(ident, vals, base)

    lag, _, _ = idf.spike_ensemble(ident.signals["e2"], ident.motion)
    log_spike = _median_spike(ident.signals["e2"], ident)
    w = (lag >= SPIKE_FIT_SPAN[0]) & (lag <= SPIKE_FIT_SPAN[1])

    def cost(theta, vals) -> float:
        log_s0, log_lam = theta
        if not (SCALE_BOUNDS[0] <= math.exp(log_lam) <= SCALE_BOUNDS[1]):
            return 1e9
        trial = {**_scaled(vals, math.exp(log_lam), d.gain, kff, kf),
                 "friction.stiffness": math.exp(log_s0)}
        sim = _median_spike(replay_plant(cfg_of(trial), ident), ident)
        return float(np.mean((sim[w] - log_spike[w]) ** 2))

    # sigma_0 on a grid for each split of the drive's lag into whole samples of delay and the
    # current loop's time constant (weakly determined by steady motion: one sample either way,
    # the same total lag); then sigma_0 and the scale together (Nelder-Mead)
    grid = np.linspace(*(math.log(b) for b in SIGMA0_BOUNDS), 11)
    best = None
    for delay in (d.delay - 1, d.delay, d.delay + 1):
        tau = d.tau + (d.delay - delay) / rate
        if delay < 1 or tau < MIN_TAU:
            continue
        vals = dict(values)
        _drive_values(vals, base, delay, tau)
        costs = [cost((g, 0.0), vals) for g in grid]
        i = int(np.argmin(costs))
        if best is None or costs[i] < best[0]:
            best = (costs[i], delay, tau, grid[i], vals)
    c0, delay, tau, g0, values = best
    res = optimize.minimize(cost, x0=np.array([g0, 0.0]), args=(values,), method="Nelder-Mead",
                            options={"xatol": 0.01, "fatol": 1e-4, "maxfev": 80,
                                     "initial_simplex": np.array([[g0, 0.0], [g0 + 0.5, 0.0],
                                                                  [g0, 0.1]])})
    log_s0, log_lam = res.x if res.fun <= c0 else (g0, 0.0)
    lam = float(math.exp(log_lam))
    values = {**_scaled(values, lam, d.gain, kff, kf), "friction.stiffness": float(math.exp(log_s0))}
    for key in (*SCALED, "motor.gain_error"):
        if key in why:
            why[key] += f"; scale x {lam:.3g} fitted on the spike"
    fc_hz = 1.0 / (2.0 * math.pi * tau)
    why["motor.current_kp"] = (f"L 2 pi f_c, f_c = {fc_hz:.3g} Hz: the drive lag "
                               f"{(d.delay / rate + d.tau) * 1e3:.3g} ms is {delay} samples and "
                               f"tau = {tau * 1e3:.3g} ms (split by the spike fit)")
    why["motor.current_ki"] = "R 2 pi f_c"
    why["controller.delay"] = f"{delay} samples of drive delay - 1 (computation delay and hold)"
    why["friction.stiffness"] = ("the fitted plant's median spike against the log's "
                                 f"({SPIKE_FIT_SPAN[0] * 1e3:g} to {SPIKE_FIT_SPAN[1] * 1e3:g} ms)")
    values = {k: (float(v) if isinstance(v, float | np.floating) else v)
              for k, v in sorted(values.items(),
                                 key=lambda kv: _SECTION_ORDER.index(kv[0].split(".")[0]))}
    cfg = cfg_of(values)
    e2_sim = replay_plant(cfg, ident)
    sim_spike = _median_spike(e2_sim, ident)
    k0 = int(round(ident.warmup * rate))

    def rms(e):
        return float(np.sqrt(np.mean(e[k0:] ** 2)))

    predicted = {"none": rms(e2_sim)}
    for steps, cand in ((1, ident.one_step), (2, ident.two_step)):
        table = idf.compensator_table(ident, cand)
        name = f"complete, {steps} step{'s' if steps == 2 else ''} (best identified)"
        predicted[name] = rms(replay_plant(cfg, ident, table))
    act_lag, k_s, c_s, r2 = actuator_lag(ident)
    return PlantFit(values, why, lag, log_spike, sim_spike, rms(ident.signals["e2"]), rms(e2_sim),
                    float(np.max(log_spike[lag >= 0])), float(np.max(sim_spike[lag >= 0])),
                    {"lag": act_lag, "stiffness": k_s, "damping": c_s, "r2": r2}, predicted,
                    {"gain": lam * d.gain, "delay": int(delay), "tau": float(tau)})
