"""Dither: a periodic command of fixed frequency and amplitude added to smooth the friction.

A classic friction compensator (Zames & Shneydor, 1976, "Dither in nonlinear systems", IEEE
Transactions on Automatic Control 21(5); Armstrong-Helouvry, Dupont & Canudas de Wit, 1994, "A
survey of models, analysis tools and compensation methods for the control of machines with
friction", Automatica 30(7), section on dither; tuned for force control by Ipri & Asada, 1995,
"Tuned dither for friction suppression during force-guided robotic assembly", IEEE/RSJ IROS): a
periodic signal, fast against the loop that is to be smoothed but slow enough for the actuator
to pass it, is added to the command. Where it keeps the contact moving - the rod's velocity
swept across zero at the dither frequency - the discontinuous friction is replaced, as the
slower loop sees it, by its average over one dither period: a smooth, nearly linear function
near zero velocity (the describing-function view), so the reversal's step is spread out. The
slow loop filters the dither itself out of what it controls.

The rules of those sources, from the rig facts:

* frequency well above the force loop's bandwidth, within the drive's (so that the dither force
  reaches the rod) and at most a Nyquist-safe fraction of the control rate. The compensator is
  not told the force loop's gains; the drive's bandwidth f_c bounds what a force loop around
  it can achieve, so the dither is placed at ``frequency_ratio`` x f_c (by default at f_c, the
  highest frequency the drive still passes at 1/sqrt(2)), at most a quarter of the rate (four
  samples a period), and quantised to a whole number N of samples per period, so that the
  waveform repeats exactly and the phase is an integer sample counter.
* amplitude, as a force at the rod, of the order of the Coulomb level F_c (the jump the dither
  must sweep the friction across): ``amplitude_ratio`` x F_c for the fundamental at the rod,
  the drive's gain at the dither frequency made up in the command.

Symbols -> names (the rig facts, :mod:`.facts`, and this kind's ``[compensator.dither]``)
    K    -> ``compensator.drive.force_per_volt``   the drive's force per command volt (N/V)
    f_c  -> ``compensator.drive.bandwidth``        the current loop's bandwidth (Hz)
    F_c  -> ``compensator.friction.coulomb``       Coulomb level (N)
    v_s  -> ``compensator.friction.stribeck_velocity``  (only with ``fade`` > 0)
    T    = 1 / rate, the control period (s)
    r_f  -> ``frequency_ratio``;  r_a -> ``amplitude_ratio``;  w -> ``waveform``
    N    -> ``Params.cycle``      samples per dither period;  f_d = 1 / (N T) (Hz)
    n    -> ``State.count``       the sample counter, 0 .. N - 1
    A_u  -> ``Params.amplitude``  peak of the dither command (V)
    v_f  -> ``Params.vfade``      = ``fade`` v_s, the velocity at which a faded dither is gone
    v_hat  velocity estimate, the filtered derivative of the stroke position
           (:mod:`milrig.control.estimation`, cutoff ``velocity_cutoff``)

Derived when the params are built (never stored in the config):

    N     = max(4, round(1 / (r_f f_c T)))
    a     = exp(-2 pi f_c T)   and   |G| = (1 - a) / |exp(j 2 pi / N) - a|
            (the drive's sampled first-order lag, :mod:`.drive`, at f_d)
    c_w   = the fundamental of one period of w (N samples, peak 1): 1 for the sine; about
            4/pi for the square and 8/pi^2 for the triangle, computed for the N samples
    A_u   = r_a F_c / (c_w K |G|)

Difference equations, per control sample k:

    v_hat[k] = H_v((p[k] - p[k-1]) / T)
    theta[k] = (n[k] + 1/2) / N                                  (the phase, in periods)
    w        = sin(2 pi theta);  sgn(1/2 - theta) (square);  the triangle of peak 1 through
               0 at theta = 0, 1/2:  4 theta, 2 - 4 theta, 4 theta - 4 on [0, 1/4), [1/4, 3/4],
               (3/4, 1)
    g[k]     = max(0, 1 - |v_hat[k]| / v_f)   if v_f > 0, else 1    (fade with the velocity)
    u_c[k]   = clamp(A_u g[k] w(theta[k]))   (0 when not armed, apply = false or A_u g = 0)
    n[k+1]   = n[k] + 1, back to 0 at N

The half-sample offset of the phase makes every waveform's N samples sum to zero, so the
dither adds no mean force. The counter is the whole phase: a run in chunks equals the run.

The counter counts every sample, armed or not, sane or not: it is the dither's clock.

Faults (:func:`milrig.control.interface.sane`): the output is held, the velocity estimator is
re-primed and only the counter advances, so the dither comes back in the phase it would have
had without the fault.

What dither can do on a rig of imposed motion (docs/compensator.md): nothing for the friction.
The stroke here is imposed by the hydraulic actuator (or the structure model), so the dither
force cannot move the rod and the friction, a function of the rod's motion, stays what it was;
the load cell measures the dither force, which lands in e2 almost one for one.
"""

from __future__ import annotations

import cmath
import math
from typing import NamedTuple

import numpy as np

from .._jit import kernel
from ..schema import Key, SchemaError
from . import cstructs as cs
from . import estimation, interface
from .facts import Facts
from .interface import Guard, Output, clamp, sane

TABLE = "dither"
NEEDS = ("e2", "position")
# what the Output slots carry (interface.output_signals; None: left at 0)
OUTPUTS = {"trigger": None, "window": None, "detect": None, "accel_pred": None,
           "accel_lpf": None}

MIN_PERIOD = 4          # samples per dither period at least: f_d <= rate / 4
MAX_PERIOD = 2**30      # samples per period at most (the C library's int32 counter)
WAVEFORMS = ("sine", "square", "triangle")
SINE, SQUARE, TRIANGLE = 0, 1, 2
TWO_PI = 2.0 * math.pi

_S = "compensator." + TABLE
KEYS: tuple[Key, ...] = (
    Key(_S, "frequency_ratio", float, 1.0, "-",
        "dither frequency as a multiple of the drive's bandwidth (compensator.drive.bandwidth), "
        "at most a quarter of the control rate, rounded to whole samples per period",
        0.01, 100.0,
        source="rule: above the force loop's bandwidth, within the drive's (Zames & Shneydor "
               "1976; Armstrong-Helouvry et al. 1994)"),
    Key(_S, "amplitude_ratio", float, 1.0, "-",
        "amplitude of the dither force's fundamental at the rod as a multiple of the Coulomb "
        "level (compensator.friction.coulomb)", 0.0, 10.0,
        source="rule: of the order of F_c, the jump the dither must sweep the friction across "
               "(Armstrong-Helouvry et al. 1994)"),
    Key(_S, "waveform", str, "sine", "-", "dither waveform", choices=WAVEFORMS,
        source="choice: the sine of the describing-function analysis"),
    Key(_S, "fade", float, 0.0, "-",
        "fade the dither out with the estimated velocity: gone at this multiple of the Stribeck "
        "velocity (compensator.friction.stribeck_velocity); 0: a constant dither",
        0.0, 1e6, source="choice: the sources' constant dither"),
    Key(_S, "velocity_cutoff", float, 20.0, "Hz", "velocity estimate: filtered-derivative cutoff",
        0.0, 1e5, lo_open=True, source="choice: the paper compensator's estimate"),
)


class Params(NamedTuple):
    est: estimation.EstimatorParams
    cycle: int         # N, samples per dither period
    waveform: int      # SINE, SQUARE or TRIANGLE
    amplitude: float   # A_u, peak of the dither command (V)
    vfade: float       # v_f (m/s); 0: no fade
    guard: Guard


class State(NamedTuple):
    est: estimation.EstimatorState
    count: int         # n, the sample counter 0 .. N - 1
    u: float           # last output (V)
    v: float           # last velocity estimate (m/s)


def period_samples(t, f: Facts, rate: float) -> int:
    """N: samples per dither period (the frequency rule)."""
    n = rate / (t.frequency_ratio * f.drive.bandwidth)
    if not n <= MAX_PERIOD:
        raise SchemaError(f"{_S}.frequency_ratio: a dither period of {n:.3g} samples "
                          f"(compensator.drive.bandwidth {f.drive.bandwidth:g} Hz at {rate:g} Hz)"
                          f" exceeds {MAX_PERIOD}")
    return max(MIN_PERIOD, int(round(n)))


def frequency(p: Params) -> float:
    """f_d (Hz): the dither frequency of params ``p``."""
    return 1.0 / (p.cycle * p.est.period)


def drive_gain(f: Facts, n: int, rate: float) -> float:
    """|G|: the gain of the drive's sampled first-order lag at one cycle per ``n`` samples."""
    a = math.exp(-2.0 * math.pi * f.drive.bandwidth / rate)
    return (1.0 - a) / abs(cmath.exp(2j * math.pi / n) - a)


def fundamental(waveform: int, n: int) -> float:
    """c_w: the amplitude of the fundamental of one period (``n`` samples) of the waveform."""
    w = np.array([wave(waveform, k, n) for k in range(n)])
    return float(2.0 / n * abs(np.sum(w * np.exp(-2j * np.pi * np.arange(n) / n))))


def amplitude(t, f: Facts, n: int, rate: float) -> float:
    """A_u (V): the peak of the dither command (the amplitude rule)."""
    code = WAVEFORMS.index(t.waveform)
    return (t.amplitude_ratio * f.friction.coulomb
            / (fundamental(code, n) * f.drive.force_per_volt * drive_gain(f, n, rate)))


def check(t, f: Facts, rate: float) -> None:
    estimation.check_cutoffs(_S, t, ("velocity_cutoff",), rate)
    period_samples(t, f, rate)


def check_limit(a_u: float, g: Guard) -> None:
    """The output limit must pass the dither's peak (a clipped dither is another waveform).
    Checked when the params are built: the peak depends on the rate."""
    if a_u > g.limit:
        raise SchemaError(f"compensator.limit: must be at least the dither's peak command "
                          f"{a_u:.4g} V ({_S}.amplitude_ratio x compensator.friction.coulomb "
                          f"through the drive's gain at the dither frequency)")


def params(t, f: Facts, g: Guard, rate: float) -> Params:
    check(t, f, rate)
    n = period_samples(t, f, rate)
    a_u = amplitude(t, f, n, rate)
    check_limit(a_u, g)
    return Params(estimation.velocity_params(t.velocity_cutoff, rate), n,
                  WAVEFORMS.index(t.waveform), a_u, t.fade * f.friction.stribeck_velocity, g)


def initial_state(p: Params) -> State:
    return State(estimation.initial_state(p.est), 0, 0.0, 0.0)


@kernel
def wave(waveform, count, period):
    """w(theta): the waveform of peak 1 at sample ``count`` of a period of ``period`` samples."""
    theta = (count + 0.5) / period
    if waveform == SQUARE:
        if theta < 0.5:
            return 1.0
        if theta > 0.5:
            return -1.0
        return 0.0
    if waveform == TRIANGLE:
        if theta < 0.25:
            return 4.0 * theta
        if theta <= 0.75:
            return 2.0 - 4.0 * theta
        return 4.0 * theta - 4.0
    return math.sin(TWO_PI * theta)


@kernel
def fade_gain(vfade, v):
    """g: 1 without a fade, else falling linearly from 1 at v = 0 to 0 at |v| = v_f."""
    if vfade > 0.0:
        g = 1.0 - abs(v) / vfade
        if g > 0.0:
            return g
        return 0.0
    return 1.0


@kernel
def step(p, s, obs):
    """One control sample. Returns ``(state, Output)``."""
    n = s.count + 1
    if n >= p.cycle:
        n = 0
    if not sane(p.guard, obs):
        st = State(estimation.reprime(s.est), n, s.u, s.v)
        return st, Output(s.u, 0, 1, 0, 0, s.v, 0.0, 0.0)
    est, v, _a, _b = estimation.step(p.est, s.est, obs.position)
    u = 0.0
    a = p.amplitude * fade_gain(p.vfade, v)
    if obs.armed != 0 and p.guard.apply != 0 and a > 0.0:   # (no -0.0 of a faded dither)
        u = clamp(p.guard, a * wave(p.waveform, s.count, p.cycle))
    return State(est, n, u, v), Output(u, 0, 0, 0, 0, v, 0.0, 0.0)


# --- the C twin (csrc/dither.c): its structs, and its params' values from the kernel's params ---

C_PARAMS = cs.Spec("milrig_dither_params", (
    cs.inline("est", cs.ESTIMATOR),
    cs.M("cycle", cs.i32, "N: samples per dither period", None,
         "{t}.frequency_ratio, compensator.drive.bandwidth, sim.rate"),
    cs.M("waveform", cs.i32, "MILRIG_WAVE_* dither waveform", None, "{t}.waveform"),
    cs.M("amplitude", cs.f64, "A_u: peak of the dither command", "V",
         "{t}.amplitude_ratio, waveform, compensator.friction.coulomb, "
         "compensator.drive.force_per_volt, bandwidth, sim.rate", tunable=True),
    cs.M("vfade", cs.f64, "v_f: |velocity| at which a faded dither is gone (0: no fade)", "m/s",
         "{t}.fade * compensator.friction.stribeck_velocity"),
    cs.inline("guard", cs.GUARD),
))
C_STATE = cs.state(
    "milrig_dither_state",
    ("est", cs.EST_STATE),
    ("count", cs.i32, "n: the sample counter, 0 .. cycle - 1"),
    ("u", cs.f64, "last output (V)"),
    ("v", cs.f64, "last velocity estimate (m/s)"),
)


def c_values(p: Params) -> dict:
    return {**cs.estimator_values(p.est, TABLE), "cycle": int(p.cycle), "waveform": int(p.waveform),
            "amplitude": float(p.amplitude), "vfade": float(p.vfade), **cs.guard_values(p.guard)}


C_TWIN = cs.CTwin("dither", C_PARAMS, C_STATE, c_values, "a periodic dither command")


# --- the kind's record (interface.Kind): what the registry, the loop and the C library take

KIND = interface.kind(
    table=TABLE, keys=KEYS, needs=NEEDS, Params=Params, State=State, params=params,
    check=check, initial_state=initial_state, step=step, outputs=OUTPUTS, c_twin=C_TWIN,
    doc="a periodic command of fixed frequency and amplitude")
