"""Predictive friction feed-forward: the friction H samples ahead from the position, through the
drive's inverse, with the friction model identified online.

Kind ``predictive``, table ``[compensator.predictive]``. The paper's compensator waits for the
friction spike to show in the force error (about 5 ms after the reversal) and then steps through
a drive that lags by another ~6 ms. This one predicts the friction from the motion, early enough
for the drive. H = d + 1 samples is the drive's horizon (a command computed at k first shows in
the measured force at k + H, :mod:`.drive`).

1. **Motion, H samples ahead.** For each fit window M_w (``fit_windows``), the least-squares
   polynomial of order q through the last M_w measured positions (the local polynomial
   smoother of Savitzky & Golay, 1964, "Smoothing and differentiation of data by simplified
   least squares procedures", here evaluated beyond the end of its window):

       pi_w[k] = p_hat_w(t_{k+H}) = sum_j w_{w,j} p[k-j]

   For a locally polynomial motion it has no lag, unlike a filtered derivative (the paper's
   20 Hz velocity lags its zero crossing by ~10 ms). v_hat, a_hat (diagnostics) come from the
   first window.
2. **Friction model.** The Dahl model (Dahl, 1968, "A solid friction model", Aerospace Corp.
   report TOR-0158(3107-18)-1) in displacement form, a normalised bristle state phi in [-1, 1]
   driven by the predicted path:

       D = pi_w[k] - pi_w[k-1],   phi[k] = phi[k-1] + (sgn(D) - phi[k-1]) (1 - exp(-|D| / lambda))

   the exact solution of d phi / dp = (1 - phi sgn(dp)) / lambda over a monotonic step - the
   steady-slip bristle of the LuGre model (Canudas de Wit, Olsson, Astrom & Lischinsky, 1995,
   "A new model for control of systems with friction") at a constant level. F_f = F_c phi
   reverses over a displacement ~lambda instead of jumping, so a reversal that comes back after
   a few microns changes the friction only a little, in the model as on the rig. phi[k] is the
   friction direction predicted for t_{k+H}.
3. **A bank of models, identified online.** One model per (fit window w, transition length
   lambda_i), lambda_i log-spaced over lambda_0 / ``transition_span`` ..
   lambda_0 * ``transition_span`` (``models`` of them), lambda_0 the rig's pre-sliding length
   ``compensator.friction.presliding``. The force observer
   y[k] = F_m_hat(t_k) - x[k] (:mod:`.drive`: the drive model driven by the whole command
   u[k-1], minus the load cell) is the friction the rig shows. Both y and each model's
   prediction for t_k (made H samples earlier) are high-passed at f_h (``highpass``; slower
   errors are removed by the force controller's integrator anyway),

       y_h[k] = alpha (y_h[k-1] + y[k] - y[k-1]),   alpha = exp(-2 pi f_h T)   (same for phi)

   and each model's Coulomb level is the scalar RLS fit (forgetting time ``adapt_time``) of
   y_h = F_c phi_h, starting from the paper's calibration F_c0 = dU K / 2 (0.15 V <-> 22.5 N).
   Its exponentially weighted a-priori squared error is its residual; the model with the
   smallest residual drives the output (a rival replaces it when 2 % smaller). Because only the
   transients are compared, a model whose transitions the measured force does not confirm -
   as on a position sensor too noisy to predict the reversals - gets a small F_c and the
   compensator fades out towards no compensation instead of injecting its noise.
4. **Drive inverse** (:mod:`.drive`): u_c[k] brings the compensator's own force to
   F_c phi[k] of the chosen model at t_{k+H} (one sample of overdrive on a fast change, then
   the level).

5. **Harm guard** (:mod:`.harm`): the target F_c phi is scaled by the guard's gain lambda in
   [0, 1], faded when the force error shows the compensation making it worse.

Parameters by rule, from the rig facts (:mod:`.facts`): K = K_f G_a, f_c and d are
``[compensator.drive]``, F_c0 is ``compensator.friction.coulomb`` (the paper's calibration
dU K / 2), lambda_0 is ``compensator.friction.presliding``; ``transition_span``, ``models``,
``fit_windows``, ``fit_order``, ``highpass`` and ``adapt_time`` are design constants
(docs/compensator.md says how each was chosen; none is set per rig or per seed).

Output: ``trigger`` is the change of the estimated friction direction s_hat, which flips when
phi crosses +-``direction_hysteresis`` (a diagnostic: the output is continuous); ``window`` is
s_hat; ``velocity`` and ``accel_pred`` are v_hat and a_hat; ``accel_lpf`` is the chosen model's
Coulomb level F_c (N), a diagnostic in that slot.

Faults (:func:`~milrig.control.interface.sane`): the output holds its last value and no model
learns; the position history is refilled from the first sane sample (the fits restart from
rest, the models see no jump), the friction states are kept; the drive's force model keeps
following the (finite) commands.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import kernel
from ..schema import Key, SchemaError
from . import cstructs as cs
from . import drive, harm, interface, ring
from .facts import Facts
from .interface import Guard, Output, Signal, clamp, sane
from .ring import Ring

TABLE = "predictive"
NEEDS = ("x", "e2", "position", "u")
# what the Output slots carry (interface.output_signals; None: left at 0)
OUTPUTS = {
    "window": Signal("direction", "-", "estimated friction direction (-1/0/+1)"),
    "detect": None,
    "accel_pred": Signal("accel_fit", "m/s^2", "acceleration of the polynomial fit"),
    "accel_lpf": Signal("coulomb_level", "N", "Coulomb level F_c of the chosen model"),
}

_S = "compensator." + TABLE
KEYS: tuple[Key, ...] = (
    drive.adapt_key(_S),
    Key(_S, "transition_span", float, 4.0, "-",
        "the bank's Dahl transition lengths span presliding / span .. presliding * span "
        "(compensator.friction.presliding: the centre)", 1.0, 1e3,
        source="choice"),
    Key(_S, "models", int, 5, "-",
        "number of Dahl models in the bank (log-spaced lambdas); 1: lambda = presliding",
        1, 32, source="choice"),
    Key(_S, "fit_windows", list, (0.02, 0.04, 0.08), "s",
        "spans of the positions in the polynomial fits; each is a bank of models", hi=8,
        source="estimate"),
    Key(_S, "fit_order", int, 2, "-", "order of the polynomial fit", 1, 4, source="estimate"),
    Key(_S, "highpass", float, 20.0, "Hz",
        "corner of the high-pass on the observed friction and the models before they are "
        "compared: about the force loop's crossover K_f G_a K_i / 2 pi (24 Hz here), below "
        "which its integrator removes errors by itself", 0.0, 1e4, source="estimate"),
    Key(_S, "direction_hysteresis", float, 0.5, "-",
        "|phi| beyond which the estimated friction direction (trigger diagnostic) flips",
        0.0, 1.0, source="choice"),
)

MAX_FIT_SAMPLES = 10000
SWITCH_MARGIN = 0.02   # a model replaces the chosen one when its residual is 2 % smaller


class Fit(NamedTuple):
    """One polynomial fit: FIR weights over its own window, newest first."""
    wp: np.ndarray   # position at t_{k+H}
    __eq__, __ne__, __hash__ = ring.eq, ring.ne, None   # arrays: compare by value


class Params(NamedTuple):
    drv: drive.DriveParams
    fits: tuple      # Fit per fit window (of different lengths)
    wv: np.ndarray   # velocity at t_k from the first (shortest) window: a diagnostic
    wa: np.ndarray   # acceleration at t_k, likewise
    lam: np.ndarray  # the bank: transition length (m) of each model, per (fit window, length)
    model_fit: np.ndarray  # the index of each model's fit (int64)
    first: int       # the model chosen at start-up
    fc0: float       # initial Coulomb level (N)
    mu: float        # RLS and residual forgetting factor per sample (1: no forgetting)
    alpha: float     # high-pass pole exp(-2 pi f_h T)
    adapt: int       # 0: keep fc0 and the first model
    fc_max: float    # Coulomb estimate bound (N)
    hyst: float
    guard: Guard
    harm: harm.HarmParams = harm.params(1000.0)   # the harm guard (:mod:`.harm`)
    __eq__, __ne__, __hash__ = ring.eq, ring.ne, None   # arrays: compare by value


class State(NamedTuple):
    """The bank's states are arrays over the models (index m, as ``Params.lam``), as in the C
    twin, written in place by :func:`step`; ``hist`` holds each model's predictions of the last
    H samples, model m in ``hist[m H : (m + 1) H]``, all H-rings sharing the head ``hist_head``
    (the newest)."""
    buf: Ring        # last M positions (M of the longest window), newest first
    primed: int      # 0: refill the history from the next sane sample
    fit_pi: np.ndarray   # per fit: predicted position p_hat(t_{k+H}) of the last sample
    fit_dpi: np.ndarray  # per fit: its last increment
    ph: np.ndarray   # per model: Dahl state predicted for t_{k+H}
    hist_head: int
    hist: np.ndarray  # per model: its predictions of the last H samples (the oldest: for t_k)
    hp: np.ndarray   # per model: high-passed Dahl state at t_k
    th1: np.ndarray  # per model: RLS Coulomb level (N)
    p11: np.ndarray  # per model: RLS variance
    res: np.ndarray  # per model: exponentially weighted squared a-priori error (N^2)
    y: float         # force observer y = F_m_hat - x of the last sample (N)
    yh: float        # y high-passed (N)
    best: int        # the chosen model
    g: float         # own force model at t_{k+H-1} (N)
    fm: float        # motor force model F_m_hat(t_k) (N)
    line: ring.Ring  # commands u[k-1] .. u[k-1-d] (drive.line)
    direction: int
    u: float
    v: float
    a: float
    harm: harm.HarmState  # the harm guard's state (:mod:`.harm`)
    __eq__, __ne__, __hash__ = ring.eq, ring.ne, None   # arrays: compare by value


def fit_weights(n: int, order: int, at: float, deriv: int, period: float) -> np.ndarray:
    """FIR weights (newest first) of the ``deriv``-th derivative at t_k + at*T of the
    least-squares polynomial of ``order`` through the last ``n`` samples."""
    t = -np.arange(n) * period
    pinv = np.linalg.pinv(np.vander(t, order + 1, increasing=True))
    te = at * period
    basis = np.zeros(order + 1)
    for m in range(deriv, order + 1):
        basis[m] = math.factorial(m) / math.factorial(m - deriv) * te ** (m - deriv)
    return ring.weights(basis @ pinv)


def fit_samples(window: float, order: int, rate: float) -> int:
    return max(order + 2, int(round(window * rate)))


def bank(centre: float, span: float, n: int) -> tuple:
    """``n`` log-spaced transition lengths from centre / span to centre * span."""
    if n == 1:
        return (float(centre),)
    return tuple(float(centre * span ** (2.0 * i / (n - 1) - 1.0)) for i in range(n))


def check(t, f: Facts, rate: float) -> None:
    if len(t.fit_windows) == 0:
        raise SchemaError(f"{_S}.fit_windows: needs at least one window")
    for w in t.fit_windows:
        n = fit_samples(w, t.fit_order, rate)
        if w <= 0.0:
            raise SchemaError(f"{_S}.fit_windows: every window must be > 0 s, got {w:g}")
        if n > MAX_FIT_SAMPLES:
            raise SchemaError(f"{_S}.fit_windows: {w:g} s is {n} samples at {rate:g} Hz, "
                              f"more than {MAX_FIT_SAMPLES}")


def params(t, f: Facts, g: Guard, rate: float) -> Params:
    """The kernel's params from the ``[compensator.predictive]`` table, the rig facts, the
    guard and the rate."""
    check(t, f, rate)
    k = f.drive.force_per_volt
    drv = drive.drive_params(k, f.drive.bandwidth, f.drive.delay, rate)
    h = drive.horizon(drv)
    ns = [fit_samples(w, t.fit_order, rate) for w in t.fit_windows]
    T = 1.0 / rate
    q = t.fit_order
    fits = tuple(Fit(fit_weights(m, q, h, 0, T)) for m in ns)
    m0 = ns[0]
    lams = bank(f.friction.presliding, t.transition_span, t.models)
    return Params(
        drv=drv, fits=fits,
        wv=fit_weights(m0, q, 0, 1, T),
        wa=fit_weights(m0, q, 0, 2, T) if q >= 2 else np.zeros(m0),
        lam=ring.weights([lam for _ in fits for lam in lams]),
        model_fit=np.array([w for w in range(len(fits)) for _ in lams], dtype=np.int64),
        first=len(lams) // 2,
        fc0=f.friction.coulomb,
        mu=math.exp(-T / t.adapt_time) if t.adapt_time > 0 else 1.0,
        alpha=math.exp(-2.0 * math.pi * t.highpass * T),
        adapt=int(t.adapt_time > 0),
        fc_max=g.limit * k,
        hyst=t.direction_hysteresis,
        guard=g, harm=harm.params(rate))


def initial_state(p: Params) -> State:
    n = max(len(f.wp) for f in p.fits)
    m, h = p.lam.size, drive.horizon(p.drv)
    return State(buf=ring.ring(n), primed=0, fit_pi=np.zeros(len(p.fits)),
                 fit_dpi=np.zeros(len(p.fits)), ph=np.zeros(m), hist_head=0,
                 hist=np.zeros(m * h), hp=np.zeros(m), th1=np.full(m, float(p.fc0)),
                 p11=np.full(m, drive.RLS_PRIOR[0]), res=np.zeros(m), y=0.0, yh=0.0,
                 best=p.first, g=0.0, fm=0.0, line=drive.line(p.drv), direction=0,
                 u=0.0, v=0.0, a=0.0, harm=harm.initial_state(h))


@kernel
def dahl(phi, dp, lam):
    """The Dahl state after a displacement ``dp``: exact for a monotonic step, written as
    phi + (sgn(dp) - phi) (1 - exp(-|dp| / lam)) so that it moves toward sgn(dp) and never
    past it, even by rounding."""
    if dp == 0.0:
        return phi
    sg = 1.0 if dp > 0.0 else -1.0
    out = phi - (sg - phi) * math.expm1(-abs(dp) / lam)
    if out > 1.0:
        return 1.0
    if out < -1.0:
        return -1.0
    return out


@kernel
def _fits_step(p, s, buf):
    """Each fit's predicted position and its increment, in place (no increment on a
    (re)start)."""
    for i in range(len(p.fits)):
        pi = ring.dot(p.fits[i].wp, buf)
        s.fit_dpi[i] = pi - s.fit_pi[i] if s.primed != 0 else 0.0
        s.fit_pi[i] = pi


@kernel
def _bank_step(p, s, yh, learn):
    """Each model's Dahl state, its Coulomb level and residual, in place; returns the new
    ``hist_head``."""
    h = p.drv.delay + 1   # drive.horizon (a plain function, not callable from the kernel)
    old = s.hist_head    # the rings' slot of the oldest prediction, overwritten by the newest
    head = (old if old > 0 else h) - 1
    new_oldest = head + h - 1 if head + h - 1 < h else head - 1
    for m in range(p.lam.size):
        base = m * h
        ph = dahl(s.ph[m], s.fit_dpi[p.model_fit[m]], p.lam[m])
        was_oldest = s.hist[base + head]
        s.hist[base + head] = s.ph[m]
        hp = p.alpha * (s.hp[m] + s.hist[base + new_oldest] - was_oldest)
        s.ph[m] = ph
        s.hp[m] = hp
        if learn:
            th1, p11, err = drive.rls1_step(s.th1[m], s.p11[m], hp, yh, p.mu, p.fc_max)
            s.th1[m] = th1
            s.p11[m] = p11
            s.res[m] = p.mu * s.res[m] + (1.0 - p.mu) * err * err
    return head


@kernel
def _select(res, start):
    """The chosen model: a running minimum of the residuals from ``start``; a model replaces
    the choice b when its residual is below (1 - SWITCH_MARGIN) res[b] (models in order)."""
    best = start
    vb = res[start]
    for m in range(res.size):
        if res[m] < (1.0 - SWITCH_MARGIN) * vb:
            best = m
            vb = res[m]
    return best


@kernel
def step(p, s, obs):
    """One control sample. Returns ``(state, Output)``."""
    # the force model follows the command even through a fault (the command is ours)
    fm, line = drive.force_model_step(p.drv, s.fm, s.line, obs.u)
    if not sane(p.guard, obs):
        st = State(s.buf, 0, s.fit_pi, s.fit_dpi, s.ph, s.hist_head, s.hist, s.hp, s.th1, s.p11,
                   s.res, s.y, s.yh, s.best, s.g, fm, line, s.direction, s.u, s.v, s.a,
                   harm.unprime(s.harm))
        return st, Output(s.u, 0, 1, s.direction, 0, s.v, s.a, s.th1[s.best])
    # 1. motion: each polynomial fit, H samples ahead
    if s.primed == 0:
        buf = ring.fill(s.buf, obs.position)
    else:
        buf = ring.push(s.buf, obs.position)
    _fits_step(p, s, buf)
    # 2. + 3. the bank: each model's Dahl state, Coulomb level and residual; the best one
    y, yh = s.y, s.yh
    learn = p.adapt != 0 and math.isfinite(obs.x)
    if math.isfinite(obs.x):
        y = fm - obs.x
        yh = p.alpha * (s.yh + y - s.y) if s.primed != 0 else 0.0
    hist_head = _bank_step(p, s, yh, learn)
    best = _select(s.res, s.best)
    phi = s.ph[best]
    th1 = s.th1[best]
    v = ring.dot(p.wv, buf)
    a = ring.dot(p.wa, buf)
    # direction diagnostic
    direction = s.direction
    if phi > p.hyst:
        direction = 1
    elif phi < -p.hyst:
        direction = -1
    trig = direction if (direction != s.direction and obs.armed != 0) else 0
    # 4. through the drive's inverse, scaled by the harm guard's gain
    target = th1 * phi if (obs.armed != 0 and p.guard.apply != 0) else 0.0
    u, g = drive.inverse_step(p.drv, s.g, harm.gain(p.harm, s.harm) * target, p.guard.limit)
    u = clamp(p.guard, u)
    hs = harm.step(p.harm, s.harm, obs.e2, target)
    st = State(buf, 1, s.fit_pi, s.fit_dpi, s.ph, hist_head, s.hist, s.hp, s.th1, s.p11, s.res,
               y, yh, best, g, fm, line, direction, u, v, a, hs)
    return st, Output(u, trig, 0, direction, 0, v, a, th1)


# --- the C twin (csrc/predictive.c): its structs, and its params' values from the kernel's params ---

C_PARAMS = cs.Spec("milrig_predictive_params", (
    cs.M("drive", cs.DRIVE, "the drive's datasheet model"),
    cs.M("n_fits", cs.i32, "fit windows", None, "{t}.fit_windows", baked=True),
    cs.M("fit_len", cs.cap(cs.i32, "FITS"), "positions in each fit", None, "{t}.fit_windows, sim.rate",
         baked=True),
    cs.M("wp", cs.cap(cs.f64, "FIT_WEIGHTS"), "the fits' weights (position at t_{k+H}), newest first",
         None, "{t}.fit_windows, fit_order, compensator.drive.delay, sim.rate"),
    cs.M("n_wv", cs.i32, "samples of the velocity and acceleration fits", None, "{t}.fit_windows",
         baked=True),
    cs.M("wv", cs.cap(cs.f64, "FIT"), "velocity fit weights (1/s)", None, "{t}.fit_windows, fit_order"),
    cs.M("wa", cs.cap(cs.f64, "FIT"), "acceleration fit weights (1/s2)", None,
         "{t}.fit_windows, fit_order"),
    cs.M("n_models", cs.i32, "models in the bank", None, "{t}.models, fit_windows", baked=True),
    cs.M("lam", cs.cap(cs.f64, "MODELS"), "transition length lambda of each model", "m",
         "compensator.friction.presliding, {t}.transition_span, models"),
    cs.M("model_fit", cs.cap(cs.i32, "MODELS"), "fit window of each model", None, "{t}.fit_windows",
         baked=True),
    cs.M("first", cs.i32, "the model chosen at start-up", None, "{t}.models"),
    cs.M("fc0", cs.f64, "initial Coulomb level", "N", "compensator.friction.coulomb"),
    cs.M("mu", cs.f64, "RLS and residual forgetting factor per sample", None,
         "{t}.adapt_time, sim.rate"),
    cs.M("alpha", cs.f64, "high-pass pole exp(-2 pi f_h T)", None, "{t}.highpass, sim.rate"),
    cs.M("adapt", cs.i32, "0: keep fc0 and the first model", None, "{t}.adapt_time > 0"),
    cs.M("fc_max", cs.f64, "Coulomb level bound", "N",
         "compensator.limit * compensator.drive.force_per_volt"),
    cs.M("hyst", cs.f64, "|phi| beyond which the direction diagnostic flips", None,
         "{t}.direction_hysteresis", tunable=True),
    cs.inline("guard", cs.GUARD),
    cs.inline("harm", cs.HARM),
))
C_STATE = cs.state(
    "milrig_predictive_state",
    ("buf_head", cs.i32, "ring of the last positions (the longest fit's length)"),
    ("buf", cs.cap(cs.f64, "FIT")),
    ("primed", cs.i32, "0: refill the history from the next sane sample"),
    ("fit_pi", cs.cap(cs.f64, "FITS"), "each fit's predicted position of the last sample"),
    ("fit_dpi", cs.cap(cs.f64, "FITS"), "its last increment"),
    ("ph", cs.cap(cs.f64, "MODELS"), "each model's Dahl state predicted for t_{k+H}"),
    ("hist_head", cs.i32, "the models' rings of their last delay + 1 predictions"),
    ("hist", cs.cap(cs.f64, "MODEL_HISTORY"),
     "model m's ring at [m (delay + 1), (m + 1) (delay + 1))"),
    ("hp", cs.cap(cs.f64, "MODELS"), "high-passed Dahl state at t_k"),
    ("th1", cs.cap(cs.f64, "MODELS"), "RLS: Coulomb level (N)"),
    ("p11", cs.cap(cs.f64, "MODELS"), "RLS variance"),
    ("res", cs.cap(cs.f64, "MODELS"), "weighted squared a-priori error (N^2)"),
    ("y", cs.f64, "force observer y = F_m_hat - x of the last sample (N)"),
    ("yh", cs.f64, "y high-passed (N)"),
    ("best", cs.i32, "the chosen model"),
    ("g", cs.f64, "own force model at t_{k+H-1} (N)"),
    *cs.DRIVE_MODEL_STATE,
    ("direction", cs.i32, "estimated friction direction (-1/0/+1)"),
    ("u", cs.f64, "last output (V)"),
    ("v", cs.f64, "last velocity estimate (m/s)"),
    ("a", cs.f64, "last acceleration estimate (m/s^2)"),
    ("harm", cs.HARM_STATE, "the harm guard's state"),
)


def c_values(p: Params) -> dict:
    key = cs.table_key(TABLE, "fit_windows")
    if len(p.fits) > cs.MAX_FITS:
        raise cs.ExportError(f"{key}: {len(p.fits)} windows exceed the C library's "
                             f"MILRIG_MAX_FITS = {cs.MAX_FITS}")
    for f in p.fits:
        cs.check_fits(len(f.wp), cs.MAX_FIT, key, "MILRIG_MAX_FIT")
    wp = tuple(float(w) for f in p.fits for w in f.wp)
    cs.check_fits(len(wp), cs.MAX_FIT_WEIGHTS, key + " (all windows)", "MILRIG_MAX_FIT_WEIGHTS")
    n_models, h = len(p.lam), drive.horizon(p.drv)
    if n_models > cs.MAX_MODELS or n_models * h > cs.MAX_MODEL_HISTORY:
        raise cs.ExportError(f"{cs.table_key(TABLE, 'models')}: {n_models} models x {h} samples exceed "
                             f"the C library's MILRIG_MAX_MODELS = {cs.MAX_MODELS} or "
                             f"MILRIG_MAX_MODEL_HISTORY = {cs.MAX_MODEL_HISTORY}")
    if len(p.wa) != len(p.wv):
        raise cs.ExportError(f"{cs.table_key(TABLE, 'fit_order')}: the velocity and acceleration fits "
                             "differ in length")
    return {"drive": cs.drive_values(p.drv, TABLE), "n_fits": len(p.fits),
            "fit_len": tuple(len(f.wp) for f in p.fits), "wp": wp, "n_wv": len(p.wv),
            "wv": cs.floats(p.wv), "wa": cs.floats(p.wa), "n_models": n_models,
            "lam": cs.floats(p.lam),
            "model_fit": tuple(int(i) for i in p.model_fit), "first": int(p.first),
            "fc0": float(p.fc0), "mu": float(p.mu), "alpha": float(p.alpha),
            "adapt": int(p.adapt), "fc_max": float(p.fc_max), "hyst": float(p.hyst),
            **cs.guard_values(p.guard), **cs.harm_values(p.harm)}


def c_capacities(values: dict) -> dict:
    return {"MILRIG_MAX_FITS": values["n_fits"], "MILRIG_MAX_FIT": max(values["fit_len"]),
            "MILRIG_MAX_FIT_WEIGHTS": len(values["wp"]), "MILRIG_MAX_MODELS": values["n_models"],
            "MILRIG_MAX_MODEL_HISTORY": values["n_models"] * (values["drive"][2] + 1)}


C_TWIN = cs.CTwin("predictive", C_PARAMS, C_STATE, c_values,
                  "predicted Dahl friction, a bank of models, the drive's inverse",
                  c_capacities)


# --- the kind's record (interface.Kind): what the registry, the loop and the C library take

KIND = interface.kind(
    table=TABLE, keys=KEYS, needs=NEEDS, Params=Params, State=State, params=params,
    check=check, initial_state=initial_state, step=step, outputs=OUTPUTS, c_twin=C_TWIN,
    doc="the friction H samples ahead from the position, through the drive's inverse")
