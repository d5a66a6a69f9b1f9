"""Sensors: the load cell (force x) and the stroke position sensor.

Each sample the analog value is corrupted by additive noise and rounded to the ADC resolution:

    x_meas[k] = q_F round((F_load(t_k) + n_F[k]) / q_F)
    p_meas[k] = q_p round((y(t_k) + n_p[k]) / q_p)

The noise sequences n_F, n_p (white, or first-order coloured for the load cell) are generated
once per run from the seed by :mod:`milrig.sim.inputs`, so a run is reproducible and a
run split into chunks sees exactly the same noise. A resolution of 0 means no quantisation.
"""

from __future__ import annotations

from typing import NamedTuple

from .._jit import kernel


class SensorParams(NamedTuple):
    force_resolution: float
    position_resolution: float


@kernel
def quantize(value, q):
    if q > 0.0:
        return q * round(value / q)
    return value


@kernel
def load_cell(p, force, noise):
    return quantize(force + noise, p.force_resolution)


@kernel
def position_sensor(p, position, noise):
    return quantize(position + noise, p.position_resolution)
