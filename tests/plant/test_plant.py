"""The plant model itself: equilibrium, small-signal dynamics, truth self-consistency, stick-slip
friction and determinism."""

from __future__ import annotations

import numpy as np
import pytest

from sim.earth import Earth
from sim.params import AX_GIMBAL, G0_MPS2, Params
from sim.rest import rest_angles
from sim.scenarios import SCENARIOS, scenario_log
from sim.sensors import SensorErrors, integrate_instrument, simulate
from sim.truth import Ascent, Env, body_inputs, maneuver_default, still


def test_equilibrium_equals_algebraic_static_solution() -> None:
    """At rest the integrated dynamics settle on the static balance of eq. (3)-(4), solved
    algebraically (sim/rest.py) for the Earth rate and the plumb line."""
    env = Env(gravity="earth", rotation=True, lat_deg=-33.9, lon_deg=151.2, alt_m=500.0,
              az_deg=30.0)
    log = simulate(still(), Params(), 0.5, env=env, quantum_rad=None)
    w, _, f = body_inputs(still(), np.zeros(1), env)
    beta, phi = rest_angles(w[0], f[0])
    # the static balance, exact: a few ulps of |phi| <= 0.3 rad; measured 8e-22 and 5e-20 on f064c97
    assert np.abs(log.beta[-1] - beta).max() < 1e-15
    assert np.abs(log.phi[-1] - phi).max() < 1e-15
    assert abs(phi[0]) > 0.2  # accelerometer 2 carries 1 g: a real check, not of zeros


def _poles(x: np.ndarray, h: float) -> np.ndarray:
    """Continuous poles of a free 2nd-order response: x[n+2] = a1 x[n+1] + a0 x[n] fitted by
    least squares, z = roots, s = ln(z) / h."""
    A = np.column_stack([x[1:-1], x[:-2]])
    a1, a0 = np.linalg.lstsq(A, x[2:], rcond=None)[0]
    return np.log(np.roots([1.0, -a1, -a0]).astype(complex)) / h


@pytest.mark.parametrize("n", range(6))
def test_small_signal_natural_frequency_and_damping(n: int) -> None:
    p = Params()
    i = n % 3
    J, c, k = (p.B[i], p.b[i], p.C[i]) if n < 3 else (p.I[i], p.kd[i], p.ky[i])
    h, steps = 1e-5, 3000
    zeros = [0.0] * (2 * steps + 1)
    coef = (J, c, k, 0.0, 0.0, 0.0, zeros, zeros, zeros, zeros, zeros)  # no rate, no force
    x = np.array(integrate_instrument(coef, h, steps, 1, x0=1e-6))
    s = _poles(x[:400], h)
    wn, zeta = abs(s[0]), -s[0].real / abs(s[0])
    # 57x and 68x measured (1.7e-9, 1.5e-9 relative) on f064c97
    assert wn == pytest.approx(np.sqrt(k / J), rel=1e-7)
    assert zeta == pytest.approx(c / (2 * np.sqrt(k * J)), rel=1e-7)
    assert 0.5 < zeta < 0.8  # the assumed parameters of docs/conventions.md


def _integrate_truth(traj, env: Env, T: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """RK4 of the strapdown equations on the truth's own rate and specific force:
    C' = C [w_ib x] - [w_ie x] C,  V' = C W + g - 2 w_ie x V - w_ie x (w_ie x R_geo),  R' = V."""
    n = round(T / h)
    t_half = 0.5 * h * np.arange(2 * n + 1)
    w, _, f = body_inputs(traj, t_half, env)
    m_co, p_l = env.frame()
    w_ie = m_co.T @ np.array([0.0, 0.0, env.earth.omega]) if env.rotation else np.zeros(3)
    r_l = m_co.T @ p_l

    def skew(v: np.ndarray) -> np.ndarray:
        return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])

    def grav(R: np.ndarray) -> np.ndarray:
        if env.gravity == "flat":
            return np.array([0.0, -G0_MPS2, 0.0])
        return m_co.T @ env.earth.gravity(p_l + m_co @ R)

    def rhs(j: int, C: np.ndarray, V: np.ndarray, R: np.ndarray) -> tuple:
        dC = C @ skew(w[j]) - skew(w_ie) @ C
        dV = (C @ f[j] + grav(R) - 2 * np.cross(w_ie, V)
              - np.cross(w_ie, np.cross(w_ie, r_l + R)))
        return dC, dV, V

    C = traj.M(np.zeros(1))[0].T
    V = traj.velocity_launch(np.zeros(1))[0]
    R = np.zeros(3)
    for k in range(n):
        j = 2 * k
        k1 = rhs(j, C, V, R)
        k2 = rhs(j + 1, *(x + 0.5 * h * d for x, d in zip((C, V, R), k1, strict=True)))
        k3 = rhs(j + 1, *(x + 0.5 * h * d for x, d in zip((C, V, R), k2, strict=True)))
        k4 = rhs(j + 2, *(x + h * d for x, d in zip((C, V, R), k3, strict=True)))
        C, V, R = (x + h / 6 * (a + 2 * b + 2 * c + d)
                   for x, a, b, c, d in zip((C, V, R), k1, k2, k3, k4, strict=True))
    return C, R


@pytest.mark.parametrize("name", ["maneuver", "ascent"])
def test_truth_is_self_consistent(name: str) -> None:
    """Integrating the truth's own body rate and specific force (RK4 at 1 kHz, independent of the
    firmware) reproduces its attitude and position."""
    sc = SCENARIOS[name]
    traj, T = sc.make(), 10.0
    C, R = _integrate_truth(traj, sc.env, T, 1e-3)
    M_true = traj.M(np.array([T]))[0]
    assert np.abs(C - M_true.T).max() < 1e-12  # RK4 at 1 kHz: 20x measured 4.9e-14 on f064c97
    R_true = traj.position_launch(np.array([T]))[0]
    # 17x measured 6e-14 relative on f064c97
    assert np.linalg.norm(R - R_true) < 1e-12 * max(1.0, np.linalg.norm(R_true))


def test_stick_slip_holds_a_stuck_pendulum() -> None:
    """Karnopp friction: under a net torque below Qco the pendulum does not move at all; above it,
    it slips and comes to rest again inside the dead band |k x - F| <= Qco."""
    p = Params()
    mL, ky, qco = p.m[0] * p.L[0], p.ky[0], 5e-3
    steps, h = 20000, 1e-4
    for W, moves in ((9.0, False), (20.0, True)):
        # accelerometer 1 (input X): F = -mL W cos x; start at x0 = 0: net torque -mL W
        zeros = [0.0] * (2 * steps + 1)
        coef = (p.I[0], p.kd[0], ky, qco, 0.0, mL, zeros, zeros, zeros, [W] * (2 * steps + 1),
                zeros)
        x = np.array(integrate_instrument(coef, h, steps, 100, x0=0.0))
        if not moves:
            assert mL * W < qco
            assert np.all(x == 0.0)
        else:
            assert np.abs(x).max() > 1e-3
            # the dead band itself (measured 0.98 Qco); 1e-9: rounding at the band's edge
            assert abs(ky * x[-1] + mL * W * np.cos(x[-1])) <= qco * (1 + 1e-9)
            assert np.all(x[-5:] == x[-1])  # stuck again


def test_runs_are_deterministic_for_a_seed() -> None:
    sc = SCENARIOS["maneuver"]
    errs = dict(noise_rad=1e-5, bias_rad=1e-5, scale=1e-4, misalign_rad=1e-4)
    a = scenario_log(sc, duration_s=0.5, errors=SensorErrors(seed=3, **errs))
    b = scenario_log(sc, duration_s=0.5, errors=SensorErrors(seed=3, **errs))
    c = scenario_log(sc, duration_s=0.5, errors=SensorErrors(seed=4, **errs))
    clean = scenario_log(sc, duration_s=0.5)
    assert np.array_equal(a.beta, b.beta) and np.array_equal(a.phi, b.phi)
    assert not np.array_equal(a.beta, c.beta)
    assert np.abs(a.beta - clean.beta).max() > 5e-6  # the errors are really applied


def test_misalignment_mixes_axes() -> None:
    """A misaligned gyro triad sees part of the other axes' rates."""
    traj, p = maneuver_default(), Params()
    clean = simulate(traj, p, 0.2, quantum_rad=None)
    mis = simulate(traj, p, 0.2, quantum_rad=None, errors=SensorErrors(misalign_rad=1e-3, seed=9))
    d = np.abs(mis.beta - clean.beta).max()
    assert 1e-6 < d < 1e-3  # 1e-3 rad x the other axes' angles: measured 4.9e-5


def test_earth_env_changes_what_the_instruments_sense() -> None:
    """With rotation on, a vehicle at rest senses the Earth rate on its gyros."""
    w, dw, f = body_inputs(Ascent(), np.array([-0.5]), Env(gravity="earth", rotation=True))
    assert np.linalg.norm(w[0]) == pytest.approx(Earth().omega, rel=1e-12)
    assert np.linalg.norm(dw[0]) < 1e-15
    assert np.linalg.norm(f[0]) == pytest.approx(9.81, abs=0.01)  # 2.7x: g varies with lat
    assert AX_GIMBAL.tolist() == [2, 0, 1]


def test_truth_writer_matches_replay_columns(tmp_path) -> None:
    from sim.csvio import SOLUTION_COLUMNS, TRUTH_HEADER, truth_csv

    t = np.linspace(0.0, 1.0, 11)
    text = truth_csv(maneuver_default(), Env(), t)
    head, *rows = text.strip().splitlines()
    assert head == TRUTH_HEADER and head.split(",") == SOLUTION_COLUMNS[:16]
    data = np.loadtxt(rows, delimiter=",")
    assert np.allclose(data[:, 13:16], maneuver_default().position_launch(t), atol=1e-12)
