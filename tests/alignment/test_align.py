"""Self-alignment at rest (sim/align.py, issue 14): levelling against the closed form, azimuth
within the reported uncertainty, `uncertain` under pure quantisation, motion refused, external
heading. Short windows and the static-balance fast path keep the run short."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.align import align, heading_of, references
from sim.align_bench import errors_deg, floor, plain_average_error_deg
from sim.params import Params
from sim.rest import rest_body_inputs
from sim.rest_scenarios import REST_CASES, RestCase, RestPose, exact_angles, rest_case_log
from sim.sensors import SensorErrors, simulate
from sim.truth import Env, M_launch2body, Maneuver

STILL = ["rest-kharkiv", "rest-kharkiv-az", "rest-equator", "rest-north", "rest-south"]


def _closed_form_up(case: RestCase) -> tuple[np.ndarray, np.ndarray]:
    """Body-up of the plumb line (closed form: M of the pose times the normalised plumb-line
    specific force of sim.earth) and the launch-frame up."""
    lat, lon, az = np.radians([case.lat_deg, case.lon_deg, case.az_deg])
    _, f_b = rest_body_inputs(lat, lon, 0.0, az, tuple(np.radians(case.pose_deg)))
    f_L, _ = references(case.lat_deg, case.lon_deg, case.az_deg)
    return f_b / np.linalg.norm(f_b), f_L / np.linalg.norm(f_L)


def _angle_deg(E: np.ndarray) -> float:
    """Rotation angle of a near-identity DCM from its skew part (acos loses precision)."""
    s = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    return math.degrees(math.asin(min(1.0, float(np.linalg.norm(s)))))


def test_still_case_is_the_plant() -> None:
    """The fast path (static balance) equals the integrated plant of sim.sensors for a posed,
    still vehicle."""
    case = REST_CASES["rest-south"]
    fast = exact_angles(case, 0.2)
    plant = simulate(case.trajectory(), Params(), 0.2, quantum_rad=None, env=case.env())
    # one balance, two evaluations: a few ulps of |angle| <= 0.2 rad (ulp 2.8e-17); measured
    # 2e-22 (beta) and 8e-17 (phi) on f064c97
    assert np.abs(plant.beta - fast.beta).max() < 1e-15
    assert np.abs(plant.phi - fast.phi).max() < 1e-15


@pytest.mark.parametrize("name", STILL)
def test_levelling_closed_form_on_exact_angles(name: str) -> None:
    """Exact angles: level angles equal the closed form of the plumb line (not the radial: that
    differs by up to 0.19 deg), and the full attitude equals the pose."""
    case = REST_CASES[name]
    r = align(exact_angles(case, 5.0), case.lat_deg, case.lon_deg, case.az_deg, quantum_rad=0.0)
    assert r.status == "ok", r.line()
    up_b, up_L = _closed_form_up(case)
    # exact angles: 15x measured 6.7e-13 deg on f064c97
    assert abs(r.level_pitch_deg - math.degrees(math.asin(up_b[0]))) < 1e-11
    assert abs(r.level_roll_deg - math.degrees(math.atan2(-up_b[2], up_b[1]))) < 1e-11
    Mt = M_launch2body(*np.radians(case.pose_deg))
    E = np.array(r.M_end) @ Mt.T
    # exact angles: rounding only; 17x measured 6e-11 deg on f064c97
    assert _angle_deg(E) < 1e-9
    assert (r.pitch_deg, r.yaw_deg, r.roll_deg) == pytest.approx(case.pose_deg, abs=1e-9)
    assert abs(r.heading_deg - math.degrees(heading_of(Mt, up_L))) < 1e-9


def test_conventions_yaw_is_the_middle_angle() -> None:
    """A heading of -120 deg comes out as (pitch, yaw, roll) near (180, -60, 180) (yaw spans
    +-90 deg), and the report's heading is -120."""
    case = RestCase("h-120", 50.0, 36.25, 0.0, (0.0, 0.0, 0.0))
    lat, lon = math.radians(50.0), math.radians(36.25)
    M = M_launch2body(0.0, math.radians(120.0), 0.0)  # heading about YC: -psi for a level body
    from sim.truth import Trajectory

    class Fixed(Trajectory):
        def euler(self, t: np.ndarray, order: int = 0) -> tuple:
            from sim.align import euler_from_M
            e = euler_from_M(M) if order == 0 else (0.0, 0.0, 0.0)
            return tuple(np.full(np.asarray(t).shape, a) for a in e)

        def accel_launch(self, t: np.ndarray) -> np.ndarray:
            return np.zeros((np.asarray(t).size, 3))

    del lat, lon
    log = simulate(Fixed(), Params(), 0.5, rate_hz=500.0, quantum_rad=None, env=case.env())
    r = align(log, 50.0, 36.25, 0.0, quantum_rad=0.0)
    assert r.status == "ok"
    # noiseless: 7x measured 1.4e-4 deg (heading) and 80x measured 1.2e-13 deg (yaw) on f064c97
    assert r.heading_deg == pytest.approx(-120.0, abs=1e-3)  # level body: about the plumb line
    assert abs(r.yaw_deg) == pytest.approx(60.0, abs=1e-11)
    # measured exactly 180 on f064c97; 1e-9 deg: rounding room
    assert abs(abs(r.pitch_deg) - 180.0) < 1e-9 and abs(abs(r.roll_deg) - 180.0) < 1e-9


@pytest.mark.parametrize("name,seed", [("rest-kharkiv", 3), ("rest-equator", 4),
                                       ("rest-north", 5), ("rest-south", 6),
                                       ("rest-kharkiv-az", 7)])
def test_azimuth_within_reported_uncertainty(name: str, seed: int) -> None:
    """1e-5 rad of pickoff noise, 30 s: heading error within 3 sigma, sigma near the floor
    (angle noise / sqrt(N) through C/H and the horizontal Earth rate), level within 4 sigma."""
    case = REST_CASES[name]
    log = rest_case_log(case, 30.0, noise_rad=1e-5, seed=seed)
    r = align(log, case.lat_deg, case.lon_deg, case.az_deg)
    assert r.status == "ok", r.line()
    lev, dh = errors_deg(case, r, r.window_s)
    assert abs(dh) < 3 * r.sigma_azimuth_deg  # bounds here: k sigma of the reported sigma
    _, _, fz = floor(case, 30.0, 1e-5)
    assert fz <= r.sigma_azimuth_deg < 1.5 * fz  # the floor; 1.5: the sway/level share
    assert lev < 4 * r.sigma_level_deg


@pytest.mark.parametrize("name,T", [("rest-kharkiv", 30.0), ("rest-kharkiv", 120.0),
                                    ("rest-equator", 60.0), ("rest-north", 30.0)])
def test_pure_quantisation_reports_uncertain(name: str, T: float) -> None:
    """No noise, no sway: the Earth rate deflects a gyro by about one quantum; the mean keeps
    the quantisation bias, so the azimuth must be `uncertain` (not a confident wrong value)."""
    case = REST_CASES[name]
    r = align(rest_case_log(case, T), case.lat_deg, case.lon_deg, case.az_deg)
    assert r.status == "uncertain", r.line()
    assert r.heading_deg is None and r.M_end is None
    assert "uncertain" in r.line()
    up_b, _ = _closed_form_up(case)  # level still comes out, within its uncertainty
    # 3 sigma of the reported sigma (measured 0.24 of the bound)
    assert abs(r.level_pitch_deg - math.degrees(math.asin(up_b[0]))) < 3 * r.sigma_level_deg


def test_external_heading_only_levels() -> None:
    """Pure quantisation with an external heading: status ok, the heading is the given one and
    the attitude is the pose within the level uncertainty."""
    case = REST_CASES["rest-kharkiv-az"]
    Mt = M_launch2body(*np.radians(case.pose_deg))
    _, up_L = _closed_form_up(case)
    h = math.degrees(heading_of(Mt, up_L))
    r = align(rest_case_log(case, 30.0), case.lat_deg, case.lon_deg, case.az_deg, heading_deg=h)
    assert r.status == "ok" and r.external_heading and r.sigma_azimuth_deg is None
    assert r.heading_deg == pytest.approx(h, abs=1e-9)  # passed through: measured 0
    lev, _ = errors_deg(case, r, r.window_s)
    assert lev < 3 * r.sigma_level_deg  # 3 sigma of the reported sigma (measured 0.49 of it)
    E = np.array(r.M_end) @ Mt.T
    assert _angle_deg(E) < 3 * r.sigma_level_deg


def test_external_heading_refused_for_vertical_body_x() -> None:
    """Body X along the plumb line (a rocket on the pad): a heading of X is undefined, so an
    external heading is refused with a reason instead of a NaN attitude."""
    case = RestCase("pad", 50.0, 36.25, 0.0, (90.19, 0.0, 0.0))
    r = align(exact_angles(case, 1.0), 50.0, 36.25, 0.0, heading_deg=10.0, quantum_rad=0.0)
    assert r.status == "refused" and r.reason == "geometry", r.line()
    r = align(exact_angles(case, 1.0), 50.0, 36.25, 0.0, quantum_rad=0.0)
    assert r.status == "ok" and np.all(np.isfinite(r.M_end))


def _sim(traj: object, env: Env, T: float, rate: float, noise: float) -> object:
    err = SensorErrors(noise_rad=noise, seed=11) if noise else None
    return simulate(traj, Params(), T, rate_hz=rate, env=env, errors=err)  # type: ignore[arg-type]


def test_motion_refused_with_a_reason() -> None:
    """A slow turn, a translation and bad input are refused with their reasons."""
    env = REST_CASES["rest-kharkiv"].env()
    turn = RestPose(pose=(0.02, 0.1, 0.0), sway=([], [(0.3, 0.02, 0.0)], []))  # 6e-3 rad/s
    r = align(_sim(turn, env, 10.0, 200.0, 1e-5), env.lat_deg, env.lon_deg, env.az_deg)
    assert r.status == "refused" and r.reason in ("rotation", "rate"), r.line()
    slow = RestPose(pose=(0.02, 0.1, 0.0), sway=([], [(0.05, 0.004, 0.0)], []))  # 2e-4 rad/s
    r = align(_sim(slow, env, 10.0, 200.0, 1e-5), env.lat_deg, env.lon_deg, env.az_deg)
    assert r.status == "refused" and r.reason == "rate", r.line()
    push = Maneuver(pitch=[], yaw=[], roll=[], accel=([(0.3, 0.8, 0.0)], [], []))
    r = align(_sim(push, env, 10.0, 200.0, 1e-5), env.lat_deg, env.lon_deg, env.az_deg)
    assert r.status == "refused" and r.reason == "acceleration", r.line()
    log = rest_case_log(REST_CASES["rest-kharkiv"], 2.0)
    log.beta[100, 1] = np.nan
    r = align(log, env.lat_deg, env.lon_deg, env.az_deg)
    assert r.status == "refused" and r.reason == "bad_input"
    assert align(rest_case_log(REST_CASES["rest-kharkiv"], 0.1), 50, 36, 0).reason == "bad_input"


def test_sway_is_followed_not_refused() -> None:
    """The parked vehicle's sway (0.05 deg at 0.5-2 Hz) passes the stationarity tests and the
    attitude at the window end is right within the reported uncertainties; a plain average of
    the rates would be off by its net turn over the window."""
    case = REST_CASES["rest-sway"]
    log = _sim(case.trajectory(), case.env(), 8.0, 250.0, 1e-5)
    r = align(log, case.lat_deg, case.lon_deg, case.az_deg)
    assert r.status == "ok", r.line()
    lev, dh = errors_deg(case, r, r.window_s)
    assert abs(dh) < 3 * r.sigma_azimuth_deg
    assert lev < 4 * r.sigma_level_deg
    assert abs(plain_average_error_deg(case, log, r.window_s)) > 4 * r.sigma_azimuth_deg
