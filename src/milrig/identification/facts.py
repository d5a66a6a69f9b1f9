"""The rig facts that ``milrig identify`` measures, each with its uncertainty, and the
``[compensator]`` table that configures every real-time kind from them.

The facts are what is known of the real rig, whatever compensator runs on it: the drive's force
per volt K, its bandwidth f_c = 1 / (2 pi tau) and delay D (samples from computing a command to
its output: the drive fit's whole-sample delay d less the zero-order hold, D = d - 1), the
Coulomb and static friction levels F_c, F_s, the Stribeck velocity v_s, the pre-sliding length
(the displacement over which friction reverses), the spike sign, the no-motion force band B and
the stroke sensor's noise. :func:`estimate` takes them from an
:class:`~milrig.identification.identify.Identification`:

* **K, F_c, F_s, D and f_c: a block bootstrap of the drive fit.** The samples of steady motion
  are cut into blocks of ``BLOCK`` s (the load-cell noise is correlated within a block, not
  across), ``REPLICATES`` resamples of the blocks (with replacement) each refit the prewhitened
  regression of the drive fit (its noise model and ripple model held) over the delays d - 1,
  d, d + 1 and time constants near the same total lag, each resample choosing its own delay
  and time constant by the smallest prediction error. v_s: the same over the fit's Stribeck
  grid at the fitted lag.
* **B and the position noise: a block bootstrap of the rest segments** (blocks of
  ``REST_BLOCK`` s). The position noise is the rms of the stroke's deviation from its
  zero-phase low-pass (the analysis filter, cutoff f_a) at rest, divided by
  sqrt(1 - 2 f_a / rate), the share of a white noise's power above f_a.
* **The spike sign: a bootstrap over the reversals** (the share of resamples that agree).
* **The pre-sliding length lambda**: around each reversal, the friction the drive fit implies
  (oriented by the new direction) against the displacement since the stroke's turning point;
  the median over the reversals crosses the midpoint of its levels before and after at
  x_1/2, and lambda = x_1/2 / ln 2 (a Dahl transition F = F_c (1 - 2 exp(-x / lambda)));
  bootstrap over the reversals. Kept only if the log resolves it (:func:`presliding`); else
  the default, and the report says so. A median already past its midpoint at the first
  displacement it reaches (static friction, no pre-sliding) is a transition shorter than the
  log can show: x_1/2 is then at most that displacement, or the travel in one sample after a
  turning point, x_1 = a T^2 / 2 (the median |a| at the reversals), whichever is larger;
  lambda is that bound / ln 2 (a controller at this rate cannot tell a shorter transition
  from it).

* **The direction asymmetry r and the level along the stroke** (:func:`levels`): the drive
  fit's regression has, on the samples of steady motion, the columns -sgn v (coefficient F_c)
  and 1 (the offset c); a friction level F_+ for v > 0 and F_- for v < 0 is
  -sgn v (F_+ + F_-) / 2 + (F_- - F_+) / 2, so F_c = (F_+ + F_-) / 2 is the mean of the two
  levels and c their half-difference: r = F_- / F_+ = (F_c + c) / (F_c - c), from the same
  block bootstrap as F_c. This takes the whole offset in motion for friction: a force offset
  of the log's own (an untared load cell, a drive offset, a weight on the rod) reads as an
  asymmetry (docs/identify.md). The level along the stroke: the same regression with the
  columns -sgn v b_j(s) added, s = (p - p_1) / (p_99 - p_1) the position over the stroke's
  1-99 % span in steady motion and b = (2 s - 1, sin 2 pi s, cos 2 pi s) (a linear trend and
  the first harmonic over the span), at the fit's lag, noise model and ripple model, block
  bootstrap as above. The level's relative variation is the rms about its mean over the
  steady samples of sum_j beta_j b_j, over F_c. Supported by the log: the position terms
  when the Wald statistic beta' Cov^-1 beta (bootstrap covariance) exceeds the
  chi-square(3) quantile of 2 sd (p = 0.0455) and the relative variation exceeds
  ``POSITION_MIN``; the asymmetry when
  |r - 1| exceeds 2 bootstrap sd and ``ASYMMETRY_MIN`` (both floors are above the fit's model
  error on the symmetric, position-independent simulated rigs of the tests, the held-out and
  the unseen sets: |r - 1| up to 0.04, the variation up to 2.4 %, which the bootstrap does not
  see). Where the position terms are supported, r is taken from the fit with them (a level
  that varies along the stroke, over a stroke not travelled alike both ways, leaks into the
  offset). Where r is not supported, 1 is written.

Each fact is a :class:`Fact`: the value (the identification's own estimate), the bootstrap's
standard deviation and its 90 % interval.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from . import identify as idf

BLOCK = 0.5              # s: bootstrap block of steady motion
REST_BLOCK = 0.2         # s: bootstrap block at rest
REPLICATES = 200
SEED = 0                 # the bootstrap's generator (the result is reproducible)
TAU_FACTORS = np.geomspace(0.5, 2.0, 9)   # time constants tried around each delay's
INTERVAL = (5.0, 95.0)   # percentiles: the 90 % interval
PRESLIDING_DEFAULT = 4e-5   # m: milrig's default (predictive.transition)
PRESLIDING_SPAN = 0.03   # s after the turning point searched for the transition
PRESLIDING_BASE = (-0.03, -0.01)   # s before it: the level before the reversal
PRESLIDING_GRID = 200    # points of the displacement grid (log-spaced, and 0)
PRESLIDING_FINE = 1e-4   # its finest displacement, a share of its span
PRESLIDING_MAX_REL_SD = 0.5   # the log resolves lambda if its bootstrap sd is below this share
PRESLIDING_MIN_NOISE = 3.0    # ... and x_1/2 is above this many position-noise rms
SUPPORT_SD = 2.0         # a dependence is supported by the log beyond this many sd ...
ASYMMETRY_MIN = 0.05     # ... and r beyond 1 +- this (the fit's model error on symmetric rigs)
POSITION_MIN = 0.03      # ... and the level's rms variation along the stroke beyond this share
POSITION_SPAN = (1.0, 99.0)   # percentiles of the stroke in steady motion: s = 0 and 1


@dataclass(frozen=True)
class Fact:
    value: float
    sd: float = float("nan")              # bootstrap standard deviation
    interval: tuple = (float("nan"), float("nan"))   # 90 % bootstrap interval
    unit: str = ""
    source: str = ""

    def comment(self, digits: int = 3) -> str:
        """'sd S, 90 % L..H UNIT: source' for a TOML comment."""
        lo, hi = self.interval
        if not math.isfinite(self.sd):
            return self.source
        return (f"sd {self.sd:.{digits}g}, 90 % {lo:.{digits}g}..{hi:.{digits}g} {self.unit}: "
                f"{self.source}").replace("  ", " ")

    def summary(self) -> dict:
        return {"value": self.value, "sd": _num(self.sd), "interval": [_num(x) for x in self.interval],
                "unit": self.unit, "source": self.source}


def _num(x: float):
    return float(x) if math.isfinite(x) else None


def _fact(value, samples, unit: str, source: str) -> Fact:
    s = np.asarray(samples, float)
    s = s[np.isfinite(s)]
    if s.size < 2:
        return Fact(float(value), unit=unit, source=source)
    lo, hi = np.percentile(s, INTERVAL)
    sd = float(np.std(s, ddof=1)) if np.ptp(s) > 0 else 0.0   # every resample alike: 0
    return Fact(float(value), sd, (float(lo), float(hi)), unit, source)


@dataclass(frozen=True)
class RigFacts:
    force_per_volt: Fact        # K, N/V
    bandwidth: Fact             # f_c, Hz
    delay: Fact                 # D = d - 1, samples (value an int)
    coulomb: Fact               # F_c, N
    static: Fact                # F_s, N
    stribeck_velocity: Fact     # v_s, m/s (0: no Stribeck term)
    presliding: Fact            # lambda, m
    presliding_estimated: bool  # False: the default (the log does not resolve it)
    spike_sign: Fact            # +-1; sd: the share of bootstrap resamples that disagree
    force_band: Fact            # B, N
    position_noise: Fact        # m rms
    delays: tuple = ()          # the delays D the drive-fit bootstrap chose, each with its share
    asymmetry: Fact = Fact(1.0)  # r as written: the estimate if supported, else 1
    # the level's multiplier along the stroke as written (level_facts): defaults unless supported
    level_trend: Fact = Fact(0.0)
    level_sin: Fact = Fact(0.0)
    level_cos: Fact = Fact(0.0)
    level_start: Fact = Fact(0.0, unit="m")
    level_span: Fact = Fact(1.0, unit="m")
    # the asymmetry and the level along the stroke, in full (identify_facts.levels)
    levels: Levels | None = dataclasses.field(default=None, compare=False)

    def replace(self, **values: float) -> RigFacts:
        """These facts with some values changed (a perturbation for the worst case)."""
        return dataclasses.replace(self, **{k: dataclasses.replace(getattr(self, k), value=v)
                                            for k, v in values.items()})

    def summary(self) -> dict:
        out = {f.name: getattr(self, f.name).summary() for f in dataclasses.fields(self)
               if isinstance(getattr(self, f.name), Fact)}
        out["presliding"]["estimated"] = self.presliding_estimated
        out["delay"]["chosen_by_bootstrap"] = [list(x) for x in self.delays]
        if self.levels is not None:
            out["asymmetry"].update(self.levels.asymmetry_summary())
            out["position_dependence"] = self.levels.position_summary()
        return out

    @property
    def step(self) -> float:
        """dU = 2 F_c / K (V): the command that moves the force by the Coulomb step."""
        return 2.0 * self.coulomb.value / self.force_per_volt.value


# --- the drive: a block bootstrap of the prewhitened regression ---------------------------------

def _blocks(index: np.ndarray, rate: float, block: float) -> np.ndarray:
    """Block labels 0..n-1 of sample indices ``index`` (blocks of ``block`` s of the log)."""
    raw = index // max(1, int(round(block * rate)))
    return np.unique(raw, return_inverse=True)[1]


def _block_sums(a: np.ndarray, x: np.ndarray, labels: np.ndarray, nb: int):
    """Per block: A'A, A'x, x'x and the sample count."""
    # np.bincount adds its weights into their bins in the samples' order, as np.add.at does
    # (the same sums bit for bit), one entry of A'A at a time: 0.66 -> 0.24 s over one held-out
    # identification's 36 calls (cProfile)
    p = a.shape[1]
    gram = np.zeros((nb, p, p))
    hx = np.zeros((nb, p))
    for i in range(p):
        for j in range(p):
            gram[:, i, j] = np.bincount(labels, a[:, i] * a[:, j], minlength=nb)
        hx[:, i] = np.bincount(labels, a[:, i] * x, minlength=nb)
    xx = np.bincount(labels, x * x, minlength=nb)
    return gram, hx, xx


def _solve(counts, gram, hx, xx):
    """theta and the residual sum of squares of each resample (rows of block ``counts``)."""
    g = np.einsum("rb,bij->rij", counts, gram)
    h = counts @ hx
    s = counts @ xx
    ridge = 1e-12 * np.trace(g, axis1=1, axis2=2)[:, None, None] * np.eye(g.shape[1])
    theta = np.linalg.solve(g + ridge, h[:, :, None])[:, :, 0]
    return theta, s - np.einsum("ri,ri->r", theta, h)


def _model(d: idf.DriveFit):
    r = d.ripple
    return None if r is None else (r.pitch, r.harmonics, bool(r.thrust))


def drive_bootstrap(ident: idf.Identification, replicates: int = REPLICATES,
                    seed: int = SEED) -> dict:
    """Resampled drive fits: arrays ``gain``, ``coulomb``, ``static``, ``delay`` (d, whole
    samples), ``tau`` (s) and ``stribeck_velocity`` (m/s), one value per resample."""
    d, m, rate = ident.drive, ident.motion, ident.rate
    keep = idf.steady_mask(m)
    keep_w = ndimage.binary_erosion(keep, structure=np.ones(2 * idf.AR_ORDER + 1), border_value=0)
    w = idf._Whitened(ident.signals["x"], ident.signals["u"], m, np.asarray(d.noise_ar), keep_w)
    vs = d.stribeck_velocity or None
    model = _model(d)
    labels = _blocks(np.flatnonzero(keep_w), rate, BLOCK)
    nb = int(labels.max()) + 1
    rng = np.random.default_rng(seed)
    counts = rng.multinomial(nb, np.full(nb, 1.0 / nb), size=replicates).astype(float)
    lag = d.delay / rate + d.tau
    grid = []
    for dd in (d.delay - 1, d.delay, d.delay + 1):
        t0 = lag - dd / rate
        if dd < 1 or t0 < idf.TAU_GRID[0]:
            continue
        grid += [(dd, t0 * f) for f in TAU_FACTORS]
    thetas, sse = [], []
    for dd, tau in grid:
        a, x = w.design(dd, tau, vs, model)
        th, s = _solve(counts, *_block_sums(a, x, labels, nb))
        thetas.append(th)
        sse.append(s)
    thetas, sse = np.array(thetas), np.array(sse)     # (grid, R, p), (grid, R)
    best = np.argmin(sse, axis=0)
    r = np.arange(replicates)
    theta = thetas[best, r]
    delays = np.array([grid[i][0] for i in best])
    taus = np.array([_parabolic_tau(grid, sse[:, j], best[j]) for j in r])
    out = {"gain": theta[:, 0], "coulomb": theta[:, 1],
           "static": theta[:, 1] + (theta[:, 2] if vs else 0.0),
           "offset": theta[:, 5 if vs else 4],
           "delay": delays, "tau": taus}
    # the Stribeck velocity on the fit's grid, at the fitted lag
    if vs:
        costs = []
        for v in idf.VS_GRID:
            a, x = w.design(d.delay, d.tau, float(v), model)
            costs.append(_solve(counts, *_block_sums(a, x, labels, nb))[1])
        out["stribeck_velocity"] = idf.VS_GRID[np.argmin(np.array(costs), axis=0)]
    else:
        out["stribeck_velocity"] = np.zeros(replicates)
    return out


def _parabolic_tau(grid, sse, i) -> float:
    """The time constant at the vertex of a parabola (in log tau) through the smallest error
    of a resample and its neighbours at the same delay (the grid point if at an edge)."""
    dd, tau = grid[i]
    same = sorted((t, s) for (g, t), s in zip(grid, sse, strict=True) if g == dd)
    ts = [t for t, _ in same]
    k = ts.index(tau)
    if k == 0 or k == len(ts) - 1:
        return float(tau)
    (t0, s0), (t1, s1), (t2, s2) = same[k - 1:k + 2]
    x0, x1, x2 = math.log(t0), math.log(t1), math.log(t2)
    den = (x0 - x1) * (x0 - x2) * (x1 - x2)
    if den == 0:
        return float(tau)
    a = (x2 * (s1 - s0) + x1 * (s0 - s2) + x0 * (s2 - s1)) / den
    b = (x2 * x2 * (s0 - s1) + x1 * x1 * (s2 - s0) + x0 * x0 * (s1 - s2)) / den
    if a <= 0:
        return float(tau)
    return float(math.exp(min(max(-b / (2 * a), x0), x2)))


# --- rest: the noise band and the position noise ------------------------------------------------

def _rest_parts(ident: idf.Identification, values: np.ndarray) -> list[np.ndarray]:
    labels, _ = ndimage.label(ident.motion.rest)
    return [values[sl] for (sl,) in ndimage.find_objects(labels)]


def _rest_blocks(parts: list[np.ndarray], rate: float) -> list[np.ndarray]:
    n = max(1, int(round(REST_BLOCK * rate)))
    return [p[i:i + n] for p in parts for i in range(0, p.size, n) if p[i:i + n].size]


def _block_resamples(blocks: list[np.ndarray], stat, replicates: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    nb = len(blocks)
    out = []
    for _ in range(replicates):
        pick = rng.integers(0, nb, nb)
        out.append(stat(np.concatenate([blocks[i] for i in pick])))
    return np.array(out)


def position_noise(ident: idf.Identification) -> tuple[float, np.ndarray]:
    """The stroke sensor's noise (m rms) at rest and its bootstrap resamples."""
    rate = ident.rate
    fa = idf.analysis_cutoff(rate)
    share = max(1e-3, 1.0 - 2.0 * fa / rate)   # of a white noise's power above f_a
    dev = ident.signals["position"] - ident.motion.p
    parts = [p - np.mean(p) for p in _rest_parts(ident, dev)]

    def stat(e):
        return float(np.sqrt(np.mean(e * e) / share))

    return stat(np.concatenate(parts)), _block_resamples(_rest_blocks(parts, rate), stat,
                                                         REPLICATES, SEED + 1)


def force_band(ident: idf.Identification) -> np.ndarray:
    """Bootstrap resamples of B = p99.9 |e2 - median| at rest (as identify's NoiseFloor)."""
    parts = [p - np.median(p) for p in _rest_parts(ident, ident.signals["e2"])]

    def stat(e):
        return float(np.percentile(np.abs(e), 99.9))

    return _block_resamples(_rest_blocks(parts, ident.rate), stat, REPLICATES, SEED + 2)


# --- the spike sign and the pre-sliding length --------------------------------------------------

def spike_sign_agreement(ident: idf.Identification) -> float:
    """The share of bootstrap resamples of the reversals whose spike sign is the identified one."""
    _, rows, _ = idf.spike_ensemble(ident.signals["e2"], ident.motion)
    rng = np.random.default_rng(SEED + 3)
    n = rows.shape[0]
    agree = [idf.spike_sign(ident.lag, rows[rng.integers(0, n, n)]) == ident.spike_sign
             for _ in range(REPLICATES)]
    return float(np.mean(agree))


@dataclass(frozen=True)
class Presliding:
    value: float           # lambda (m)
    samples: np.ndarray    # bootstrap resamples
    resolved: bool         # the log resolves it
    reason: str            # why not, if not
    displacement: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))  # m
    curve: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))   # N, median
    bound: bool = False    # the transition is shorter than the log shows: value is its bound


def _transition_rows(ident: idf.Identification, grid: np.ndarray) -> np.ndarray:
    """Per clean reversal: the friction implied by the drive fit, oriented by the new direction
    and less its level before the reversal, at the displacements ``grid`` since the turning
    point (NaN beyond the reversal's span)."""
    m, rate = ident.motion, ident.rate
    f = ident.friction_estimate()
    pos = m.p
    span = int(round(PRESLIDING_SPAN * rate))
    b0, b1 = (int(round(t * rate)) for t in PRESLIDING_BASE)
    rows = []
    for c, n in zip(m.rev_index, m.rev_dir, strict=True):
        lo, hi = c - span, c + span
        if lo + b0 < 0 or hi > pos.size:
            continue
        k = lo + int(np.argmin(n * pos[lo:c + 1]))          # the turning point
        disp = n * (pos[k:hi] - pos[k])
        disp = np.maximum.accumulate(disp)                 # monotonic after the turn
        base = float(np.median(n * f[c + b0:c + b1]))
        fr = n * f[k:hi] - base
        ok = np.flatnonzero(np.diff(disp) > 0) + 1
        if ok.size < 3:
            continue
        row = np.interp(grid, disp[ok], fr[ok], left=np.nan, right=np.nan)
        rows.append(row)
    return np.array(rows).reshape(-1, grid.size)


def _half_crossing(grid: np.ndarray, curve: np.ndarray, rise: float) -> tuple[float, bool]:
    """The first displacement at which ``curve`` reaches half of ``rise`` (NaN if never), and
    whether it is past half already at its first defined point (the transition is shorter than
    the displacements the log shows; that point's displacement is then an upper bound)."""
    finite = np.flatnonzero(np.isfinite(curve))
    above = np.flatnonzero(np.nan_to_num(curve, nan=-np.inf) >= 0.5 * rise)
    if not above.size:
        return float("nan"), False
    i = above[0]
    if i == finite[0] or not math.isfinite(curve[i - 1]):
        return float(grid[i]), i == finite[0]
    x0, x1, y0, y1 = grid[i - 1], grid[i], curve[i - 1], curve[i]
    return (float(x0 + (0.5 * rise - y0) / (y1 - y0) * (x1 - x0)) if y1 != y0 else float(x1),
            False)


def presliding(ident: idf.Identification, noise: float) -> Presliding:
    """The pre-sliding length (module docstring), and whether the log resolves it: the median
    transition must reach its half within the span, its bootstrap sd be below
    ``PRESLIDING_MAX_REL_SD`` of it, and x_1/2 exceed ``PRESLIDING_MIN_NOISE`` x the position
    noise ``noise``, unless the transition is shorter than the log shows (then the bound of
    the module docstring)."""
    d, m = ident.drive, ident.motion
    rise = 2.0 * d.coulomb                      # from -F_c to +F_c (oriented)
    top = 20.0 * PRESLIDING_DEFAULT
    grid = np.concatenate(([0.0], np.geomspace(PRESLIDING_FINE * top, top, PRESLIDING_GRID - 1)))
    rows = _transition_rows(ident, grid)
    if rows.shape[0] < idf.MIN_REVERSALS:
        return Presliding(PRESLIDING_DEFAULT, np.zeros(0), False,
                          f"only {rows.shape[0]} reversals give a transition")
    one_sample = 0.5 * float(np.median(np.abs(m.a[m.rev_index]))) / ident.rate ** 2

    def half(r):
        x, within = _half_crossing(grid, np.nanmedian(r, axis=0), rise)
        return (max(x, one_sample) if within else x), within

    def lam(r):
        return half(r)[0] / math.log(2.0)

    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # all-NaN columns at the far end
        x_half, within = half(rows)
        value = x_half / math.log(2.0)
        curve = np.nanmedian(rows, axis=0)
        rng = np.random.default_rng(SEED + 4)
        n = rows.shape[0]
        samples = np.array([lam(rows[rng.integers(0, n, n)]) for _ in range(REPLICATES)])
    if not math.isfinite(value):
        return Presliding(PRESLIDING_DEFAULT, samples, False,
                          f"the median transition does not reach half of 2 F_c within "
                          f"{top * 1e6:.3g} um", grid, curve)
    good = samples[np.isfinite(samples)]
    sd = float(np.std(good, ddof=1)) if good.size > 1 else float("inf")
    if good.size < 0.9 * samples.size or sd > PRESLIDING_MAX_REL_SD * value:
        return Presliding(PRESLIDING_DEFAULT, samples, False,
                          f"too uncertain (x_1/2 / ln 2 = {value * 1e6:.3g} um, bootstrap sd "
                          f"{sd * 1e6:.3g} um)", grid, curve)
    if within:
        return Presliding(value, samples, True, "", grid, curve, bound=True)
    if value * math.log(2.0) < PRESLIDING_MIN_NOISE * noise:
        return Presliding(PRESLIDING_DEFAULT, samples, False,
                          f"the transition ({value * math.log(2.0) * 1e6:.3g} um to half) is "
                          f"within {PRESLIDING_MIN_NOISE:g} x the position noise", grid, curve)
    return Presliding(value, samples, True, "", grid, curve)


# --- the asymmetry and the level along the stroke ------------------------------------------------

@dataclass(frozen=True, eq=False)   # (holds arrays: compared by identity)
class Levels:
    """The friction level's direction asymmetry and its variation along the stroke (module
    docstring): estimates, bootstrap sd and whether the log supports them."""
    r: float                      # the asymmetry estimate F_- / F_+ (-)
    r_samples: np.ndarray         # its bootstrap resamples
    r_sd: float
    r_supported: bool
    r_from: str                   # "drive fit" or "drive fit with the position terms"
    span: tuple                   # (p_1, p_99) m: s = 0 and 1
    names: tuple                  # the position terms b_j
    beta: np.ndarray              # N, their coefficients
    beta_sd: np.ndarray           # N
    variation: float              # rms of sum beta_j b_j about its mean (steady samples) / F_c
    variation_sd: float
    wald: float                   # beta' Cov^-1 beta
    wald_limit: float             # the chi-square(3) quantile of SUPPORT_SD sd
    position_supported: bool
    coulomb: float                # N: F_c of the fit with the position terms
    shape_samples: np.ndarray | None = None   # the resamples of a_j = beta_j / F_c (R x N)

    @property
    def shape(self) -> np.ndarray:
        """a_j = beta_j / F_c (F_c of the fit with the position terms): the level's multiplier
        m = 1 + sum a_j b_j(s) along the stroke (compensator.friction.level_trend, _sin, _cos)."""
        return np.asarray(self.beta, float) / self.coulomb

    @property
    def shape_writable(self) -> bool:
        """The position terms are supported and their multiplier positive over the span
        (abs(a_1) + hypot(a_2, a_3) < 1, the compensators' check)."""
        a = self.shape
        return bool(self.position_supported and np.all(np.isfinite(a))
                    and abs(a[0]) + math.hypot(a[1], a[2]) < 1.0)

    def asymmetry_summary(self) -> dict:
        return {"estimate": _num(self.r), "estimate_sd": _num(self.r_sd),
                "supported": self.r_supported, "from": self.r_from,
                "rule": f"supported if abs(r - 1) > {SUPPORT_SD:g} sd and > {ASYMMETRY_MIN:g}; "
                        "else 1 is written"}

    def position_summary(self) -> dict:
        return {"terms": list(self.names), "span_m": [float(x) for x in self.span],
                "coefficients_n": [float(x) for x in self.beta],
                "coefficients_sd_n": [float(x) for x in self.beta_sd],
                "relative_variation": _num(self.variation),
                "relative_variation_sd": _num(self.variation_sd),
                "wald": _num(self.wald), "wald_limit": _num(self.wald_limit),
                "supported": self.position_supported, "coulomb_n": _num(self.coulomb),
                "rule": f"supported if the Wald statistic > the chi-square(3) quantile of "
                        f"{SUPPORT_SD:g} sd and the relative variation > {POSITION_MIN:g}"}


POSITION_TERMS = ("2 s - 1", "sin 2 pi s", "cos 2 pi s")


def _position_basis(p: np.ndarray, span: tuple) -> np.ndarray:
    """b_j(s), s = (p - p_1) / (p_99 - p_1): the columns of :data:`POSITION_TERMS`."""
    s = (p - span[0]) / (span[1] - span[0])
    return np.column_stack((2.0 * s - 1.0, np.sin(2.0 * np.pi * s), np.cos(2.0 * np.pi * s)))


def _ratio(fc, c):
    """r = (F_c + c) / (F_c - c) (NaN unless both levels are positive)."""
    fc, c = np.asarray(fc, float), np.asarray(c, float)
    ok = (fc - c > 0) & (fc + c > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ok, (fc + c) / np.where(ok, fc - c, 1.0), np.nan)


def _sd(samples) -> float:
    s = np.asarray(samples, float)
    s = s[np.isfinite(s)]
    return float(np.std(s, ddof=1)) if s.size > 1 else float("nan")


def levels(ident: idf.Identification, boot: dict, replicates: int = REPLICATES,
           seed: int = SEED) -> Levels:
    """The asymmetry and the level along the stroke (module docstring); ``boot`` the drive
    bootstrap (:func:`drive_bootstrap`, its ``coulomb`` and ``offset``)."""
    from scipy import stats

    d, m, rate = ident.drive, ident.motion, ident.rate
    keep = idf.steady_mask(m)
    keep_w = ndimage.binary_erosion(keep, structure=np.ones(2 * idf.AR_ORDER + 1), border_value=0)
    w = idf._Whitened(ident.signals["x"], ident.signals["u"], m, np.asarray(d.noise_ar), keep_w)
    vs = d.stribeck_velocity or None
    a, x = w.design(d.delay, d.tau, vs, _model(d))
    span = tuple(float(q) for q in np.percentile(m.p[keep], POSITION_SPAN))
    basis = _position_basis(m.p, span)
    a = np.hstack((a, w._w(-np.sign(m.v)[:, None] * basis)))
    labels = _blocks(np.flatnonzero(keep_w), rate, BLOCK)
    nb = int(labels.max()) + 1
    rng = np.random.default_rng(seed)   # the drive bootstrap's resamples of the same blocks
    counts = rng.multinomial(nb, np.full(nb, 1.0 / nb), size=replicates).astype(float)
    counts = np.vstack((np.ones(nb), counts))   # row 0: the whole log
    theta = _solve(counts, *_block_sums(a, x, labels, nb))[0]
    io = 5 if vs else 4                          # the offset's column (_design)
    k = basis.shape[1]
    beta, fc_pos, c_pos = theta[:, -k:], theta[:, 1], theta[:, io]
    g = basis[keep] @ beta.T                     # the level's position part, per resample
    var = np.sqrt(np.mean((g - g.mean(axis=0)) ** 2, axis=0)) / np.abs(fc_pos)
    cov = np.cov(beta[1:].T)
    try:
        wald = float(beta[0] @ np.linalg.solve(cov, beta[0]))
    except np.linalg.LinAlgError:
        wald = float("nan")
    limit = float(stats.chi2.ppf(stats.chi2.cdf(SUPPORT_SD ** 2, 1), k))
    pos_ok = bool(math.isfinite(wald) and wald > limit and var[0] > POSITION_MIN)
    if pos_ok:
        r, r_samples, r_from = (float(_ratio(fc_pos[0], c_pos[0])), _ratio(fc_pos[1:], c_pos[1:]),
                                "the drive fit with the position terms")
    else:
        r, r_samples, r_from = (float(_ratio(d.coulomb, d.offset)),
                                _ratio(boot["coulomb"], boot["offset"]), "the drive fit")
    r_sd = _sd(r_samples)
    good = np.isfinite(r_samples)
    r_ok = bool(math.isfinite(r) and math.isfinite(r_sd) and good.mean() >= 0.9
                and abs(r - 1.0) > max(SUPPORT_SD * r_sd, ASYMMETRY_MIN))
    return Levels(r, r_samples, r_sd, r_ok, r_from, span, POSITION_TERMS, beta[0],
                  np.std(beta[1:], axis=0, ddof=1), float(var[0]), _sd(var[1:]), wald, limit,
                  pos_ok, float(fc_pos[0]), beta[1:] / fc_pos[1:, None])


def _cached(ident: idf.Identification, name: str, make):
    """``make()`` once per identification (the plant fit and the facts both read these)."""
    cache = ident.__dict__.setdefault("_facts_cache", {})
    if name not in cache:
        cache[name] = make()
    return cache[name]


def drive_bootstrap_of(ident: idf.Identification) -> dict:
    """:func:`drive_bootstrap` of ``ident`` at its defaults, computed once."""
    return _cached(ident, "drive_bootstrap", lambda: drive_bootstrap(ident))


def levels_of(ident: idf.Identification) -> Levels:
    """:func:`levels` of ``ident`` at its defaults, computed once."""
    return _cached(ident, "levels", lambda: levels(ident, drive_bootstrap_of(ident)))


def asymmetry_fact(lv: Levels) -> Fact:
    """r as written: the estimate if the log supports it, else 1 (with the estimate's sd)."""
    f = _fact(lv.r, lv.r_samples, "-", "")
    if lv.r_supported:
        return dataclasses.replace(f, source=f"F_- / F_+ from {lv.r_from}; block bootstrap "
                                             f"({REPLICATES} x {BLOCK:g} s blocks)")
    return Fact(1.0, f.sd, f.interval, "-",
                f"not supported by the log (estimate {lv.r:.4g} from {lv.r_from}: abs(r - 1) "
                f"within {SUPPORT_SD:g} sd or {ASYMMETRY_MIN:g}): 1, symmetric")


LEVEL_KEYS = ("level_trend", "level_sin", "level_cos")   # a_j of POSITION_TERMS, in order


def level_facts(lv: Levels) -> dict:
    """compensator.friction.level_trend, _sin, _cos, _start, _span as written: a_j = beta_j / F_c
    over s = (p - p_1) / (p_99 - p_1) where the log supports the position dependence (and the
    multiplier stays positive over the span), else the defaults (0, 0, 0, 0 m, 1 m: m = 1)."""
    src = (f"the level along the stroke, -sgn v x ({', '.join(POSITION_TERMS)}) in the drive "
           f"fit, over F_c of that fit; block bootstrap ({REPLICATES} x {BLOCK:g} s blocks)")
    if not lv.shape_writable:
        why = ("not supported by the log" if not lv.position_supported else
               "supported, but abs(a_1) + hypot(a_2, a_3) >= 1 (m would not stay positive)")
        # (the estimates with their sd are in facts.position_dependence)
        out = {k: Fact(0.0, unit="-", source=f"{why}: 0, no position dependence")
               for k in LEVEL_KEYS}
        out["level_start"] = Fact(0.0, unit="m", source=f"{why}: the default")
        out["level_span"] = Fact(1.0, unit="m", source=f"{why}: the default")
        return out
    out = {k: _fact(a, lv.shape_samples[:, j], "-", src)
           for j, (k, a) in enumerate(zip(LEVEL_KEYS, lv.shape, strict=True))}
    p1, p99 = lv.span
    out["level_start"] = Fact(float(p1), unit="m",
                              source=f"s = 0: the {POSITION_SPAN[0]:g}th percentile of the "
                                     "position in steady motion")
    out["level_span"] = Fact(float(p99 - p1), unit="m",
                             source=f"s = 1: the {POSITION_SPAN[1]:g}th percentile, less s = 0's")
    return out


# --- all the facts -------------------------------------------------------------------------------

def _widened(f: Fact, other: float, what: str) -> Fact:
    """``f`` with a systematic term: half its distance to ``other``, an independent estimate of
    the same fact, combined with the bootstrap's sd; the interval reaches both estimates."""
    if not (math.isfinite(other) and math.isfinite(f.sd)):
        return f
    sd = math.hypot(f.sd, 0.5 * (other - f.value))
    lo, hi = f.interval
    return Fact(f.value, sd, (min(lo, other), max(hi, other)), f.unit,
                f"{f.source}; {what} {other:.4g} {f.unit} (half the difference added to the sd)")


def estimate(ident: idf.Identification, fitted=None) -> tuple[RigFacts, Presliding]:
    """The rig facts of ``ident`` with their uncertainties (module docstring). With the plant
    fitted to the log (``fitted``, :class:`~milrig.identification.plant_fit.PlantFit`), the spike
    fit is a second estimate: half the distance to its gain and Coulomb level is added to their
    sd, and its split of the drive's lag into delay and time constant (the steady motion tells
    the total lag well, its split weakly) widens the delay's and the bandwidth's intervals."""
    d, rate = ident.drive, ident.rate
    boot = drive_bootstrap_of(ident)
    src = f"drive fit; block bootstrap ({REPLICATES} x {BLOCK:g} s blocks)"
    lag = d.delay / rate + d.tau
    # the time constant at each resample's own total lag, at the fit's delay
    taus = d.tau + (boot["delay"] / rate + boot["tau"] - lag)
    fc = 1.0 / (2.0 * math.pi * np.maximum(taus, 1e-5))
    seen = set(int(v) for v in boot["delay"])
    if fitted is not None and fitted.drive:
        seen.add(int(fitted.drive["delay"]))
    delay_vals, delay_counts = np.unique(boot["delay"] - 1, return_counts=True)
    pos_value, pos_samples = position_noise(ident)
    pre = presliding(ident, pos_value)
    lv = levels_of(ident)
    agree = spike_sign_agreement(ident)
    lam_fact = (_fact(pre.value, pre.samples, "m", "the friction transition against the "
                      "displacement after the turning point" + (
                          ": complete at the first displacement the log shows, an upper bound"
                          if pre.bound else "") + "; bootstrap over the reversals")
                if pre.resolved else
                Fact(pre.value, unit="m", source=f"default: not resolved by the log ({pre.reason})"))
    delay_fact = _fact(d.delay - 1, boot["delay"] - 1, "samples",
                       f"the drive fit's {d.delay} samples to the force less the hold; {src}")
    bandwidth = _fact(1.0 / (2.0 * math.pi * d.tau), fc, "Hz",
                      f"1 / (2 pi tau), tau = {d.tau * 1e3:.3g} ms; {src}")
    if len(seen) > 1:
        # the split of the lag into delay and time constant is uncertain: the intervals span
        # every split seen (same total lag); the bandwidth's sd stays that at this split
        lo, hi = min(seen) - 1, max(seen) - 1
        alt = [1.0 / (2.0 * math.pi * (lag - s_ / rate)) for s_ in seen if lag - s_ / rate > 1e-5]
        why = "" if fitted is None else f"; the plant's spike fit: {fitted.drive['delay'] - 1}"
        delay_fact = Fact(delay_fact.value, max(delay_fact.sd, 0.5 * (hi - lo)), (lo, hi),
                          "samples", f"{delay_fact.source}{why}")
        blo, bhi = bandwidth.interval
        bandwidth = Fact(bandwidth.value, bandwidth.sd, (min(blo, *alt), max(bhi, *alt)), "Hz",
                         f"{bandwidth.source}; the interval spans the delays {lo}-{hi} at the "
                         "same total lag")
    gain = _fact(d.gain, boot["gain"], "N/V", src)
    coulomb = _fact(d.coulomb, boot["coulomb"], "N", src)
    if fitted is not None and fitted.drive:
        # the spike fit scales the gain and the friction levels together (plant_fit.SCALED)
        scale = fitted.drive["gain"] / d.gain
        gain = _widened(gain, fitted.drive["gain"], "the plant's spike fit")
        coulomb = _widened(coulomb, scale * d.coulomb, "the plant's spike fit")
    facts = RigFacts(
        force_per_volt=gain,
        bandwidth=bandwidth,
        delay=delay_fact,
        coulomb=coulomb,
        static=_fact(max(d.static, d.coulomb), np.maximum(boot["static"], boot["coulomb"]), "N",
                     src if d.stribeck_velocity else "no Stribeck term fitted: F_s = F_c"),
        stribeck_velocity=_fact(d.stribeck_velocity, boot["stribeck_velocity"], "m/s",
                                "drive fit (grid); bootstrap over the grid"
                                if d.stribeck_velocity else "no Stribeck term fitted"),
        presliding=lam_fact, presliding_estimated=pre.resolved,
        spike_sign=Fact(float(ident.spike_sign), 1.0 - agree, (float(ident.spike_sign),) * 2, "",
                        f"{agree:.0%} of {REPLICATES} resamples of the reversals agree"),
        force_band=_fact(ident.noise.band, force_band(ident), "N",
                         f"p99.9 of |e2| at rest; block bootstrap ({REST_BLOCK:g} s blocks)"),
        position_noise=_fact(pos_value, pos_samples, "m",
                             "rms of the stroke less its low-pass at rest; block bootstrap"),
        delays=tuple((int(v), float(c) / boot["delay"].size)
                     for v, c in zip(delay_vals, delay_counts, strict=True)),
        asymmetry=asymmetry_fact(lv), levels=lv, **level_facts(lv),
    )
    return facts, pre
