"""The plant's analytic truth is self-consistent (finite differences), and its sensor model is
in static balance at rest."""

from __future__ import annotations

import numpy as np

from sim.params import G0_MPS2, Params
from sim.sensors import simulate
from sim.truth import maneuver_default, still


def _skew_to_vec(s: np.ndarray) -> np.ndarray:
    return np.stack([s[..., 2, 1], s[..., 0, 2], s[..., 1, 0]], -1)


def test_body_rate_satisfies_poisson_equation() -> None:
    man, t, h = maneuver_default(), np.linspace(0.0, 20.0, 41), 1e-6
    dM = (man.M(t + h) - man.M(t - h)) / (2 * h)
    # eq. (7): dM/dt = -[w x] M  =>  [w x] = -dM M^T
    w_fd = _skew_to_vec(-np.einsum("nij,nkj->nik", dM, man.M(t)))
    w, dw = man.omega_body(t)
    # central differences, h = 1e-6: 7x and 36x measured (1.4e-9, 2.8e-9) on f064c97
    assert np.abs(w_fd - w).max() < 1e-8
    w1, _ = man.omega_body(t + h)
    w0, _ = man.omega_body(t - h)
    assert np.abs((w1 - w0) / (2 * h) - dw).max() < 1e-7


def test_velocity_and_position_integrate_acceleration() -> None:
    man, t, h = maneuver_default(), np.linspace(0.0, 30.0, 31), 1e-5
    v_fd = (man.position_launch(t + h) - man.position_launch(t - h)) / (2 * h)
    a_fd = (man.velocity_launch(t + h) - man.velocity_launch(t - h)) / (2 * h)
    # rounding eps |x| / h dominates at h = 1e-5; 10x and 9x measured (3e-9, 1.1e-9) on f064c97
    assert np.abs(v_fd - man.velocity_launch(t)).max() < 3e-8
    assert np.abs(a_fd - man.accel_launch(t)).max() < 1e-8
    assert np.allclose(man.position_launch(np.zeros(1)), 0.0)


def test_sensors_at_rest_read_the_static_balance() -> None:
    p = Params()
    log = simulate(still(), p, 0.1, quantum_rad=None)
    # gyro angles zero at zero rate; accelerometer 2 (phi_X, input Y): ky phi = -m L g cos(phi)
    assert np.abs(log.beta).max() < 1e-12
    phi_x = log.phi[-1, 0]
    assert abs(p.ky[1] * phi_x + p.m[1] * p.L[1] * G0_MPS2 * np.cos(phi_x)) < 1e-12
    assert abs(log.phi[-1, 1]) < 1e-12
    # accelerometer 1 (phi_Z, input X, cross Y): ky phi = -m L g sin(phi)  ->  phi = 0
    assert abs(log.phi[-1, 2]) < 1e-12
