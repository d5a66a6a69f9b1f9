"""What a compensator would do on the rig of a log: the identified force loop in closed loop.

The log of a rig without compensation holds the force error e2[k] and the command u[k] the force
controller sent. A compensator adds u_c to the command; through the identified force loop -
the PI controller on e2 (K_p, K_i) and the drive from command to force, K G(q) with
G(q) y[k] = alpha y[k-1] + (1 - alpha) u[k-d] - that extra command changes the load-cell force
by K G(du), and the controller answers the change of error, so, the loop being linear in the
command,

    e2'[k] = e2[k] - K (G du)[k]
    du[k]  = K_p (e2'[k] - e2[k]) + K_i T sum_{j<k} (e2'[j] - e2[j]) + u_c[k]
    u_c[k] = compensator(e2'[k], position[k], ...)

with the logged friction, noise and demand left exactly as they were (the stroke's motion is
imposed by the actuator, so friction does not depend on the force; the change of the demand z
through the structure model is neglected). The compensator is the real kernel
(:func:`milrig.control.interface.step`), reacting to the compensated error, so its detection,
buffer and two-step logic act as they would on the rig. With u_c = 0 the prediction is the log
itself, exactly.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import kernel, kernel_array
from ..control import interface, registry
from ..control.interface import Observation


class Loop(NamedTuple):
    """The identified force loop at control rate ``rate`` (Hz)."""
    rate: float
    gain: float    # K, N/V
    delay: int     # d >= 1 samples
    tau: float     # s
    kp: float      # V/N
    ki: float      # V/(N s)


class Predicted(NamedTuple):
    e2: np.ndarray       # N
    u_c: np.ndarray      # V
    trigger: np.ndarray  # int8


@kernel
def _closed_loop(cp, cs, e2, z, pos, u, gain, alpha, delay, kp, ki, period, armed_from,
                 out_e, out_uc, out_trig):
    n = e2.size
    du = np.zeros(n)
    y = 0.0
    integ = 0.0
    for k in range(n):
        y = alpha * y + ((1.0 - alpha) * du[k - delay] if k >= delay else 0.0)
        e = e2[k] - gain * y
        u_prev = u[k - 1] + du[k - 1] if k >= 1 else 0.0
        obs = Observation(z[k], z[k] - e, e, pos[k], u_prev, 1 if k >= armed_from else 0)
        cs, o = interface.step(cp, cs, obs)
        de = e - e2[k]
        du[k] = kp * de + integ + o.u_c
        integ += ki * de * period
        out_e[k] = e
        out_uc[k] = o.u_c
        out_trig[k] = o.trigger
    return cs


def closed_loop(loop: Loop, params, e2, position, z=None, u=None, armed_from: int = 0) -> Predicted:
    """The log's force error with the compensator of ``params`` in the identified loop."""
    e2 = kernel_array(e2)
    n = e2.size
    pos = kernel_array(position)
    zz = e2 if z is None else kernel_array(z)
    uu = np.zeros(n) if u is None else kernel_array(u)
    alpha = math.exp(-1.0 / (loop.tau * loop.rate)) if loop.tau > 0 else 0.0
    out = Predicted(np.empty(n), np.empty(n), np.empty(n, np.int8))
    _closed_loop(params, registry.initial_state(params), e2, zz, pos, uu, float(loop.gain),
                 alpha, int(max(1, loop.delay)), float(loop.kp), float(loop.ki),
                 1.0 / loop.rate, int(armed_from), *out)
    return out
