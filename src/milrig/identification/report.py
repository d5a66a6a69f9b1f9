"""What ``milrig identify`` writes: the compensator's config table, the numbers, the report.

* :func:`compensator_toml`: a TOML file whose ``[compensator]`` table alone (kind included)
  configures the compensator, each value commented with the rule and the measurement it comes
  from; ``milrig run --config`` and ``milrig replay --config`` take it, alone or after a rig's
  own config (``--config rig.toml --config compensator.toml``).
* :func:`summary`: every identified number as plain JSON.
* :func:`markdown`: the report, with the figures that justify each number (the spike ensemble
  aligned on the reversals, the noise histogram at rest, force against velocity, the predicted
  error with and without compensation).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..schema import format_value
from .identify import ENVELOPE_FRACTIONS, FT_FRACTIONS, MIN_SAVING, TWO_STEP_MARGIN, Identification


def _cell(text: str) -> str:
    """``text`` safe inside a Markdown table cell."""
    return text.replace("|", "\\|")


def _pct(x: float) -> str:
    return f"{x * 100:.0f} %"


def _ms(s: float) -> str:
    return f"{s * 1e3:.3g} ms"


def reasons(ident: Identification) -> dict[str, str]:
    """Per key of the ``[compensator.paper]`` table: where its value comes from."""
    n, sh, c = ident.noise, ident.spike, ident.chosen
    one, two = ident.one_step, ident.two_step
    q = c.force_threshold / n.band if n.band > 0 else float("nan")
    g = (c.envelope[1] / sh.rise_rate) if len(c.envelope) > 1 and sh.rise_rate > 0 else 0.0
    return {
        "steps": (f"predicted RMS(e2): one step {one.rms_e2:.3g} N, two steps {two.rms_e2:.3g} N "
                  f"(two only if {TWO_STEP_MARGIN:.0%} better); {ident.rms_e2_log:.3g} N in the log"),
        "force_threshold": (f"{q:.2f} B, B = {n.band:.3g} N the p99.9 of |e2| in "
                            f"{n.seconds:.3g} s at rest; F_T / B in {list(FT_FRACTIONS)} "
                            "chosen by the closed-loop prediction"),
        "step2_threshold": "F_T (paper section 7: step 2 when |e2| re-crosses F_T)",
        "horizon": (f"{1.5:g} x {_ms(ident.lead_p95)}, the p95 lead of the reversal on the "
                    "estimated velocity's zero crossing (paper section 5.1: 30 ms on 20 ms)"),
        "buffer": (f"2 x the spike's duration {_ms(sh.duration)} (paper section 6: 40 ms on "
                   f"20 ms), at most 0.2 / f95 = {_ms(0.2 / max(ident.motion_frequency, 1e-3))}"),
        "envelope": (f"N = {len(c.envelope)} samples, G_T = {g:.2g} x the spike's rise rate "
                     f"{sh.rise_rate:.3g} N/s (fractions {list(ENVELOPE_FRACTIONS)}; chosen by "
                     "the closed-loop prediction)"),
        "envelope_duration": f"N / rate = {len(c.envelope)} / {ident.rate:g} Hz",
        "extension": (f"max(5 ms, spike peak at {_ms(sh.t_peak)} - p5 lead)"),
        "velocity_cutoff": (f"4 x f95 = 4 x {ident.motion_frequency:.3g} Hz, the frequency below "
                            "which 95 % of the stroke velocity's power lies (paper: 20 Hz on "
                            "0.1-5 Hz)"),
        "accel_cutoff": "velocity_cutoff / 2 (paper: 10 Hz on 20 Hz)",
    }


def fact_reasons(ident: Identification) -> dict[str, dict[str, str]]:
    """Per rig fact (``[compensator.drive]``, ...): where its value comes from."""
    d, n = ident.drive, ident.noise
    fit = f"drive fit, {d.samples / ident.rate:.3g} s of steady motion"
    return {
        "drive": {"force_per_volt": f"K, {fit}; the Coulomb step dU = 2 F_c / K = {d.step():.4g} V",
                  "bandwidth": f"1 / (2 pi tau), tau = {_ms(d.tau)} ({fit})",
                  "delay": (f"{d.delay} samples from the logged command to the force, less the "
                            "one sample a command takes to show")},
        "friction": {"coulomb": f"F_c, {fit}",
                     "static": "F_s of the fitted Stribeck curve",
                     "stribeck_velocity": "v_s of the fitted Stribeck curve",
                     "spike_sign": (f"sign of the median e2 after a + to - reversal "
                                    f"({ident.spikes.shape[0]} reversals)")},
        "noise": {"force_band": f"B, the p99.9 of |e2| in {n.seconds:.3g} s at rest"},
    }


# where the keys of the other kinds' tables come from (identify_kinds.kind_tables)
KIND_KEY_RULES = {"velocity_cutoff": "the paper's identified velocity_cutoff"}
# the facts' keys -> the RigFacts field that holds their value and uncertainty
FACT_FIELDS = {("drive", "force_per_volt"): "force_per_volt", ("drive", "bandwidth"): "bandwidth",
               ("drive", "delay"): "delay", ("friction", "coulomb"): "coulomb",
               ("friction", "static"): "static",
               ("friction", "stribeck_velocity"): "stribeck_velocity",
               ("friction", "presliding"): "presliding", ("friction", "spike_sign"): "spike_sign",
               ("friction", "asymmetry"): "asymmetry",
               **{("friction", k): k for k in ("level_trend", "level_sin", "level_cos",
                                               "level_start", "level_span")},
               ("noise", "force_band"): "force_band", ("noise", "position"): "position_noise"}


def _facts_lines(tuned, table: dict) -> list[str]:
    """The facts' tables, each value commented with its uncertainty and source."""
    out = ["# The rig facts identified from the log, each with its bootstrap sd, 90 % interval",
           "# and source; every kind derives its parameters from them by its module's rule."]
    for name in ("drive", "friction", "noise"):
        out += ["", f"[compensator.{name}]"]
        for key, value in table[name].items():
            fact = getattr(tuned.facts, FACT_FIELDS[(name, key)])
            out.append(f"{key} = {format_value(value)}  # {fact.comment()}")
    return out


def compensator_toml(ident: Identification, log_name: str, tuned=None) -> str:
    """The identified ``[compensator]`` table as a commented TOML file; with ``tuned``
    (:class:`~milrig.identification.kinds.Tuned`) the chosen kind, the facts and every
    kind's table."""
    table = ident.table() if tuned is None else tuned.table(ident)
    why = reasons(ident)
    c = ident.chosen
    lines = [f"# Compensator identified by milrig identify from {log_name}",
             f"# ({ident.duration:.3g} s at {ident.rate:g} Hz, {ident.spikes.shape[0]} clean "
             f"reversals, {ident.noise.seconds:.3g} s at rest).",
             "# Use alone (milrig run --config THIS) or after the rig's own config",
             "# (milrig run --config rig.toml --config THIS; milrig replay LOG --config THIS).",
             "", "[compensator]"]
    if tuned is not None:
        kind_why = tuned.choice.reason
    elif ident.kind == "none":
        kind_why = ident.warnings[-1] if ident.warnings else "not predicted to help"
    else:
        kind_why = (f"the paper's compensator; predicted RMS(e2) {c.rms_e2:.3g} N against "
                    f"{ident.rms_e2_log:.3g} N without (compensate only if {MIN_SAVING:.0%} better)")
    lines.append(f"kind = {format_value(table['kind'])}  # {kind_why}")
    if "limit" in table:
        lines.append(f"limit = {format_value(table['limit'])}  # 1.25 x the largest |u_c| asked for")
    if tuned is not None:
        lines += [""] + _facts_lines(tuned, table)
    else:
        for name, why_fact in fact_reasons(ident).items():
            lines += ["", f"[compensator.{name}]"]
            for key, value in table[name].items():
                lines.append(f"{key} = {format_value(value)}  # {why_fact.get(key, '')}")
    lines += ["", "[compensator.paper]"]
    for key, value in table["paper"].items():
        lines.append(f"{key} = {format_value(value)}  # {why.get(key, '')}")
    for name, sub in table.items():
        if not isinstance(sub, dict) or name in ("paper", "drive", "friction", "noise"):
            continue
        lines += ["", f"[compensator.{name}]"]
        for key, value in sub.items():
            rule = KIND_KEY_RULES.get(key, "the paper's identified value" if name == "shaped"
                                      else "")
            lines.append(f"{key} = {format_value(value)}  # {rule}")
    return "\n".join(lines) + "\n"


def summary(ident: Identification, tuned=None) -> dict:
    """The identified numbers as JSON-able values (SI units); with ``tuned`` also the facts,
    every kind's prediction and the choice."""
    out = _summary(ident)
    if tuned is not None:
        from .kinds import RULE

        out["compensator"] = tuned.table(ident)
        out["facts"] = tuned.facts.summary()
        out["facts"]["presliding"]["reason"] = tuned.presliding.reason
        pred = tuned.prediction
        out["kinds"] = None if pred is None else {
            "rows": [r.summary() for r in pred.rows], "none_total_n": pred.none_total,
            "floor_total_n": pred.floor_total, "seeds": list(pred.seeds), "runs": pred.runs,
            "perturbations": pred.perturbations, "margin": pred.margin}
        out["chosen"] = {"kind": tuned.kind, "reason": tuned.choice.reason,
                         "forced": tuned.choice.forced, "rule": RULE}
    return out


def _summary(ident: Identification) -> dict:
    d, ctl, n, sh = ident.drive, ident.controller, ident.noise, ident.spike
    return {
        "log": {"source": ident.source, "rate_hz": ident.rate, "duration_s": ident.duration,
                "rest_s": n.seconds, "reversals": int(ident.spikes.shape[0]),
                "rms_e2_n": ident.rms_e2_log},
        "drive": {"gain_n_per_v": d.gain, "gain_se": d.gain_se, "delay_samples": d.delay,
                  "time_constant_s": d.tau, "lag_s": d.delay / ident.rate + d.tau,
                  "coulomb_n": d.coulomb, "coulomb_se": d.coulomb_se, "static_n": d.static,
                  "stribeck_velocity_m_s": d.stribeck_velocity, "viscous_n_s_m": d.viscous,
                  "mass_term_kg": d.mass, "noise_rms_n": d.noise_rms,
                  "noise_ar": list(d.noise_ar), "samples": d.samples},
        "ripple": _ripple_summary(d.ripple),
        "gain": {"identified_n_per_v": d.gain, "profile_range_n_per_v": list(d.gain_range),
                 "nominal_n_per_v": ident.nominal_gain, "gain_error": ident.gain_error},
        "controller": {"kff_v_per_n": ctl.kff, "kp_v_per_n": ctl.kp, "ki_v_per_n_s": ctl.ki,
                       "residual_rms_v": ctl.residual_rms},
        "noise_at_rest": {"band_p999_n": n.band, "rms_n": n.rms, "step_rms_n": n.step_rms},
        "spike": {"sign": ident.spike_sign, "peak_n": sh.peak, "t_peak_s": sh.t_peak,
                  "t_half_s": sh.t_half, "duration_s": sh.duration, "rise_rate_n_s": sh.rise_rate},
        "window": {"motion_f95_hz": ident.motion_frequency, "lead_p95_s": ident.lead_p95},
        "prediction": {"rms_e2_none_n": ident.rms_e2_log,
                       "rms_e2_one_step_n": ident.one_step.rms_e2,
                       "rms_e2_two_step_n": ident.two_step.rms_e2,
                       "rms_e2_chosen_n": ident.chosen.rms_e2 if ident.kind != "none"
                       else ident.rms_e2_log,
                       "candidates": len(ident.candidates)},
        "compensator": ident.table(),
        "warnings": list(ident.warnings),
    }


def _ripple_summary(r) -> dict | None:
    if r is None:
        return None
    return {"pitch_m": r.pitch, "pitch_range_m": list(r.pitch_range),
            "detent_harmonics": list(r.harmonics), "detent_n": r.detent_amplitude,
            "detent_coefficients_n": [list(c) for c in r.detent], "offset_m": r.offset,
            "thrust": r.thrust_amplitude, "thrust_coefficients": list(r.thrust),
            "stroke_span_m": r.stroke_span, "bic_drop": r.bic_drop,
            "gain_range_n_per_v": list(r.gain_range)}


def _ripple_row(ident: Identification) -> str:
    r = ident.drive.ripple
    if r is None:
        return ("| force ripple | none that pays for itself (BIC): no position-periodic force "
                "found |")
    thrust = (f", thrust ripple {r.thrust_amplitude:.2%} of the drive force at pitch / 6"
              if r.thrust else "")
    return (f"| force ripple | pitch {r.pitch * 1e3:.4g} mm (95 % profile "
            f"{r.pitch_range[0] * 1e3:.4g}-{r.pitch_range[1] * 1e3:.4g} mm), detent "
            f"{r.detent_amplitude:.3g} N at pitch / 2 (harmonics {list(r.harmonics)}), offset "
            f"{r.offset * 1e3:.3g} mm{thrust}; stroke span {r.stroke_span * 1e3:.3g} mm |")


FACT_ROWS = (("drive gain K", "force_per_volt", 1.0, "N/V", "{:.4g}"),
             ("drive bandwidth f_c", "bandwidth", 1.0, "Hz", "{:.4g}"),
             ("computation delay d (drive delay - 1: the hold)", "delay", 1.0, "samples", "{:.3g}"),
             ("Coulomb friction F_c", "coulomb", 1.0, "N", "{:.4g}"),
             ("static friction F_s", "static", 1.0, "N", "{:.4g}"),
             ("Stribeck velocity v_s", "stribeck_velocity", 1e3, "mm/s", "{:.3g}"),
             ("pre-sliding length", "presliding", 1e6, "um", "{:.3g}"),
             ("spike sign", "spike_sign", 1.0, "", "{:+.0f}"),
             ("friction asymmetry r (as written)", "asymmetry", 1.0, "", "{:.4g}"),
             ("level along the stroke a_1, of 2 s - 1 (as written)", "level_trend", 1.0, "",
              "{:.4g}"),
             ("level along the stroke a_2, of sin 2 pi s (as written)", "level_sin", 1.0, "",
              "{:.4g}"),
             ("level along the stroke a_3, of cos 2 pi s (as written)", "level_cos", 1.0, "",
              "{:.4g}"),
             ("stroke position of s = 0 (as written)", "level_start", 1e3, "mm", "{:.4g}"),
             ("stroke span of s = 0 to 1 (as written)", "level_span", 1e3, "mm", "{:.4g}"),
             ("no-motion band B", "force_band", 1.0, "N", "{:.3g}"),
             ("position noise", "position_noise", 1e6, "um rms", "{:.3g}"))


def facts_markdown(tuned) -> list[str]:
    """The table of the rig facts with their uncertainties."""
    out = ["## The rig facts", "",
           "Written as `[compensator.drive]`, `[compensator.friction]` and `[compensator.noise]`"
           "; every kind derives its parameters from them (`milrig.control.facts`). The "
           "uncertainty is a bootstrap (`milrig.identification.facts`).", "",
           "| fact | value | sd | 90 % interval | from |", "|---|---|---|---|---|"]
    for label, name, scale, unit, fmt in FACT_ROWS:
        f = getattr(tuned.facts, name)
        lo, hi = f.interval
        sd = fmt.replace("+", "").format(f.sd * scale) if np.isfinite(f.sd) else "–"
        iv = (f"{fmt.format(lo * scale)} – {fmt.format(hi * scale)}" if np.isfinite(lo) else "–")
        out.append(f"| {label} | {fmt.format(f.value * scale)} {unit}".rstrip() + f" | {sd} | {iv} | "
                   f"{_cell(f.source)} |")
    if not tuned.facts.presliding_estimated:
        out += ["", f"**The pre-sliding length is milrig's default**: the log does not resolve "
                    f"it ({tuned.presliding.reason})."]
    if tuned.facts.levels is not None:
        out += [""] + levels_markdown(tuned.facts.levels)
    return out + [""]


def levels_markdown(lv) -> list[str]:
    """The direction asymmetry and the level along the stroke, each with its bootstrap sd and
    whether the log supports it (:func:`~milrig.identification.facts.levels`)."""
    from .facts import ASYMMETRY_MIN, POSITION_MIN, SUPPORT_SD

    yes = {True: "**supported by the log**", False: "not supported by the log"}
    r_line = (f"- **Direction asymmetry** r = F_- / F_+ (the Coulomb level for v < 0 over that for "
              f"v > 0; F_c is their mean): {lv.r:.4g} ± {lv.r_sd:.2g} (bootstrap sd, from "
              f"{lv.r_from}), {yes[lv.r_supported]} (abs(r - 1) beyond {SUPPORT_SD:g} sd and "
              f"{ASYMMETRY_MIN:g}); written: "
              + (f"{lv.r:.4g}." if lv.r_supported else "1 (symmetric).")
              + " The whole force offset in motion is taken for friction: a force offset of the "
                "log's own reads as an asymmetry.")
    terms = ", ".join(f"{n}: {b:+.3g} ± {sd:.2g} N" for n, b, sd in
                      zip(lv.names, lv.beta, lv.beta_sd, strict=True))
    p_line = (f"- **Level along the stroke** (s = 0 at {lv.span[0] * 1e3:.3g} mm, 1 at "
              f"{lv.span[1] * 1e3:.3g} mm): {terms}; the level's rms variation "
              f"{lv.variation:.2%} ± {lv.variation_sd:.2%} of F_c, Wald statistic "
              f"{lv.wald:.3g} against {lv.wald_limit:.3g} ({SUPPORT_SD:g} sd), "
              f"{yes[lv.position_supported]} (beyond {SUPPORT_SD:g} sd and {POSITION_MIN:.0%}); "
              + ("written as the level's multiplier m = 1 + a_1 (2 s - 1) + a_2 sin 2 pi s + "
                 "a_3 cos 2 pi s, a_j = the coefficients over F_c "
                 f"({', '.join(f'{a:+.4g}' for a in lv.shape)}: "
                 "compensator.friction.level_trend, level_sin, level_cos, level_start, "
                 "level_span), which coulomb and lugre apply."
                 if lv.shape_writable else
                 "written: no position dependence (m = 1)."))
    return ["### Asymmetry and position dependence", "", r_line, p_line]


def kinds_rows(tuned) -> list[tuple[str, str, str, str, str]]:
    """(kind, predicted total, share, worst-case share (where), verdict) per kind."""
    pred = tuned.prediction
    rows = [("none", f"{pred.none_total:.3g} N", "0 %", "–", "the baseline"),
            ("frictionless floor", f"{pred.floor_total:.3g} N", "100 %", "–", "the bound")]
    for r in pred.rows:
        if not np.isfinite(r.total):
            rows.append((r.kind, "–", "–", "–", f"unsuitable: {r.reason}"))
            continue
        verdict = ("**chosen**" if r.kind == tuned.kind else
                   "suitable" if r.suitable else f"unsuitable: {r.reason}")
        rows.append((r.kind, f"{r.total:.3g} ± {r.total_sd:.2g} N", _pct(r.share),
                     f"{_pct(r.worst_share)} ({r.worst_case})", verdict))
    return rows


def kinds_markdown(tuned) -> list[str]:
    """The table of kinds on the fitted plant, the rule and the choice."""
    from .kinds import RULE, SIGMAS

    pred = tuned.prediction
    out = ["## Every kind on the fitted plant", ""]
    if pred is None:
        return out + [f"Not predicted: {tuned.choice.reason}.", ""]
    out += [f"Each kind, configured from the facts, run on the plant fitted to the log "
            f"(`plant.toml`, milrig's road run) over seeds {', '.join(map(str, pred.seeds))}, "
            "against no compensation and the frictionless floor; share = (none − it) / "
            "(none − floor) of the total RMS(e1) + RMS(e2). The worst case reruns each kind with "
            f"the facts perturbed one at a time ({len(pred.perturbations)} cases: "
            f"{'; '.join(pred.perturbations)}; ±{SIGMAS:g} sd). {pred.runs} runs.", "",
            "| kind | predicted total | share of removable | worst-case share | verdict |",
            "|---|---|---|---|---|"]
    out += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in kinds_rows(tuned)]
    out += ["", f"Rule: {RULE}. **Written: `kind = \"{tuned.kind}\"`** ({tuned.choice.reason}).",
            ""]
    return out


def kinds_text(tuned) -> str:
    """The table of kinds for the console."""
    if tuned.prediction is None:
        return f"kind {tuned.kind}: {tuned.choice.reason}"
    rows = [("kind", "total", "share", "worst share", "verdict"), *kinds_rows(tuned)]
    w = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = ["  ".join(c.ljust(w[i]) if i < 4 else c for i, c in enumerate(r)).replace("**", "")
             for r in rows]
    return "\n".join([*lines, f"kind {tuned.kind}: {tuned.choice.reason}"])


def markdown(ident: Identification, log_name: str, figures: dict[str, str], tuned=None) -> str:
    """The report: each number with the measurement and rule behind it, and the figures; with
    ``tuned`` the facts, every kind's prediction and the choice."""
    d, ctl, n, sh, c = ident.drive, ident.controller, ident.noise, ident.spike, ident.chosen
    why = reasons(ident)
    table = ident.table() if tuned is None else tuned.table(ident)
    out = [f"# Identified compensator: {log_name}", "",
           f"{ident.duration:.3g} s at {ident.rate:g} Hz; {n.seconds:.3g} s at rest; "
           f"{ident.spikes.shape[0]} clean velocity reversals; RMS(e2) {ident.rms_e2_log:.3g} N "
           "(after the first second).", ""]
    for w in ident.warnings:
        out += [f"**Warning:** {w}", ""]
    if tuned is not None:
        out += kinds_markdown(tuned) + facts_markdown(tuned)
    out += ["## The compensator", "",
            f"`kind = \"{table['kind']}\"`, written to `compensator.toml`; the paper's table "
            "(the tuning of `complete`, `profile-only` and `threshold-only`):", "",
            "| key | value | from |", "|---|---|---|"]
    for key, value in table["paper"].items():
        out.append(f"| `{key}` | `{format_value(value)}` | {_cell(why.get(key, ''))} |")
    others = {k: v for k, v in table.items() if isinstance(v, dict) and k != "paper"}
    if others:
        out += ["", "The other tables written (the facts, and what the other kinds take from the "
                "paper's table):", "", "| table | keys |", "|---|---|"]
        out += [f"| {k} | " + _cell(", ".join(f"`{key} = {format_value(val)}`"
                                              for key, val in v.items())) + " |"
                for k, v in others.items()]
    out += ["", "## The rig, as identified", "",
            "| quantity | value |", "|---|---|",
            f"| drive gain K | {d.gain:.4g} N/V (s.e. {d.gain_se:.2g}; {d.gain_range[0]:.4g}-"
            f"{d.gain_range[1]:.4g} over the lags and pitches the fit cannot tell apart) |",
            f"| gain against the feedforward's | 1 / K_ff = {ident.nominal_gain:.4g} N/V: "
            f"gain error K K_ff - 1 = {ident.gain_error:+.1%} |",
            _ripple_row(ident),
            f"| drive lag | {d.delay} samples + first order {_ms(d.tau)} |",
            f"| Coulomb friction F_c | {d.coulomb:.3g} N (s.e. {d.coulomb_se:.2g}) |",
            f"| static friction F_s, Stribeck velocity v_s | {d.static:.3g} N, "
            f"{d.stribeck_velocity * 1e3:.3g} mm/s |",
            f"| viscous friction | {d.viscous:.3g} N s/m |",
            f"| load-cell noise in motion (fit residual) | {d.noise_rms:.3g} N rms |",
            f"| force controller | K_ff {ctl.kff:.4g} V/N, K_p {ctl.kp:.4g} V/N, "
            f"K_i {ctl.ki:.4g} V/(N s) (residual {ctl.residual_rms:.2g} V) |",
            f"| no-motion error band B (p99.9 of \\|e2\\|) | {n.band:.3g} N (rms {n.rms:.3g} N) |",
            f"| spike | sign {ident.spike_sign:+d}, median peak {sh.peak:.3g} N at "
            f"{_ms(sh.t_peak)}, half peak at {_ms(sh.t_half)}, over after {_ms(sh.duration)} |",
            f"| motion | 95 % of the velocity's power below {ident.motion_frequency:.3g} Hz |", "",
            "## Prediction", "",
            "Each candidate compensator (F_T, envelope, one or two steps) runs in closed loop on "
            "the identified force loop over this log (`milrig.identification.prediction`): the log's "
            "friction, noise and demand are kept, the compensation and the controller's answer "
            "to it are added through the identified drive.", "",
            "| | RMS(e2) predicted |", "|---|---|",
            f"| no compensation (the log) | {ident.rms_e2_log:.3g} N |",
            f"| best one step | {ident.one_step.rms_e2:.3g} N |",
            f"| best two steps | {ident.two_step.rms_e2:.3g} N |",
            f"| the paper's choice ({ident.kind}, {c.steps} step{'s' if c.steps == 2 else ''}) | "
            f"{(c.rms_e2 if ident.kind != 'none' else ident.rms_e2_log):.3g} N |", ""]
    captions = {
        "spikes": "e2 aligned on the reversals (oriented so the spike is positive): median, "
                  "interquartile band and 40 single spikes; F_T and the detection envelope.",
        "noise": "e2 at rest: histogram, the band B (p99.9) and F_T.",
        "force_velocity": "Friction implied by the drive fit (K y - x - m_a a + c) against the "
                          "stroke velocity, and the fitted steady-state curve.",
        "prediction": "e2 of the log and e2 predicted with the paper's chosen candidate.",
        "ripple": "Force periodic in the stroke position implied by the drive fit (x - K y + "
                  "F_f + m_a a - c) against the position, and the fitted ripple.",
    }
    out += ["## Figures", ""]
    for key, name in figures.items():
        out += [f"![{key}]({name})", "", f"*{captions.get(key, '')}*", ""]
    return "\n".join(out)


def figures(ident: Identification, out_dir: str | Path, t0: float = 0.0,
            window: tuple[float, float] | None = None) -> dict[str, str]:
    """Draw the report's figures into ``out_dir``; ``{key: file name}``. ``t0``: the log's
    own time of its first sample; ``window``: the span prediction.png draws (on that clock)."""
    from . import figures as fig

    out = Path(out_dir)
    names = {"spikes": "spikes.png", "noise": "noise_at_rest.png",
             "force_velocity": "force_velocity.png", "ripple": "ripple.png",
             "prediction": "prediction.png"}
    fig.spikes(ident, out / names["spikes"])
    fig.noise(ident, out / names["noise"])
    fig.force_velocity(ident, out / names["force_velocity"])
    fig.ripple(ident, out / names["ripple"])
    fig.prediction(ident, out / names["prediction"], t0=t0, window=window)
    return names


def rms_table(ident: Identification) -> np.ndarray:
    """Predicted RMS(e2) of every candidate, as rows (steps, F_T, N, G, rms)."""
    return np.array([(c.steps, c.force_threshold, len(c.envelope),
                      c.envelope[1] if len(c.envelope) > 1 else 0.0, c.rms_e2)
                     for c in ident.candidates])
