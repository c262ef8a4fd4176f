"""The C instrument integrator (sim/_rk4.c) against the Python reference it replaces
(sim/sensors.py integrate_instrument_py, the previous implementation kept verbatim), bit for bit,
friction included; and the plant cache (sim/cache.py): hits, invalidation, two writers."""

from __future__ import annotations

import multiprocessing as mp
from pathlib import Path

import numpy as np
import pytest

from sim import _rk4, cache, sensors
from sim.params import Params
from sim.scenarios import SCENARIOS
from sim.sensors import SensorErrors, integrate_instrument, integrate_instrument_py, simulate
from sim.truth import Maneuver, body_inputs, maneuver_default

pytestmark = pytest.mark.skipif(_rk4.load() is None, reason="no C compiler: Python plant only")


@pytest.fixture(autouse=True)
def _own_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SINS_CACHE_DIR", str(tmp_path / "cache"))


def _coefs(qco: np.ndarray, h: float, n: int) -> list[tuple]:
    sc = SCENARIOS["maneuver"]
    p = Params()
    p.Qco = qco
    t_half = -0.5 + 0.5 * h * np.arange(2 * n + 1)
    w, dw, f = body_inputs(sc.make(), t_half, sc.env)
    return sensors._forcing(p, w, dw, f, SensorErrors(misalign_rad=1e-3, seed=5))


@pytest.mark.parametrize("qco", [(0.0, 0.0, 0.0), (2e-5, 1e-4, 5e-4)])
def test_c_rk4_is_bit_identical_to_the_python_reference(qco: tuple) -> None:
    """Six misaligned instruments on the maneuver, 1 s at 10 kHz: every sub-step equal. With
    friction the accelerometers both stick and slip (both branches are exercised)."""
    h, n = 1e-4, 10000
    for m, cf in enumerate(_coefs(np.array(qco), h, n)):
        ref = np.array(integrate_instrument_py(cf, h, n, 1))
        c = np.array(integrate_instrument(cf, h, n, 1))
        assert c.shape == ref.shape == (n + 1,)
        assert np.array_equal(c, ref), f"instrument {m + 1}: {np.abs(c - ref).max()}"
        if m >= 3 and qco[0] > 0.0:
            stuck = int((np.diff(ref) == 0.0).sum())
            assert 0 < stuck < n, f"accelerometer {m - 2}: stuck {stuck} of {n} steps"


def test_c_rk4_agrees_on_the_stick_slip_pendulum_and_a_free_response() -> None:
    """The hand-built cases of tests/plant/test_plant.py (x0, v0 given, sampling every 100)."""
    p = Params()
    steps, h = 20000, 1e-4
    zeros = [0.0] * (2 * steps + 1)
    for W in (9.0, 20.0):
        coef = (p.I[0], p.kd[0], p.ky[0], 5e-3, 0.0, p.m[0] * p.L[0], zeros, zeros, zeros,
                [W] * (2 * steps + 1), zeros)
        assert integrate_instrument(coef, h, steps, 100, x0=0.0) == \
            integrate_instrument_py(coef, h, steps, 100, x0=0.0)
    coef = (p.B[0], p.b[0], p.C[0], 0.0, 0.0, 0.0, zeros, zeros, zeros, zeros, zeros)
    assert integrate_instrument(coef, h, steps, 7, x0=1e-6, v0=-3e-4) == \
        integrate_instrument_py(coef, h, steps, 7, x0=1e-6, v0=-3e-4)


def test_c_rk4_refuses_a_short_forcing() -> None:
    p = Params()
    short = [0.0] * 10
    coef = (p.B[0], p.b[0], p.C[0], 0.0, 0.0, 0.0, short, short, short, short, short)
    with pytest.raises(ValueError, match="at least 21"):
        integrate_instrument(coef, 1e-4, 10, 1)
    with pytest.raises(ValueError):
        integrate_instrument(coef, 1e-4, 4, 0)


def test_simulate_matches_the_python_plant(monkeypatch: pytest.MonkeyPatch) -> None:
    """The whole simulate() with friction, errors and quantisation, C against Python, uncached:
    the C path goes in blocks of forcing (12000 sub-steps here: two blocks), Python in one."""
    monkeypatch.setenv("SINS_PLANT_CACHE", "0")
    p = Params()
    p.Qco = np.array([1e-4, 1e-4, 1e-4])
    errs = dict(noise_rad=1e-5, bias_rad=1e-5, scale=1e-4, misalign_rad=1e-4, seed=2)
    c = simulate(maneuver_default(), p, 0.2, errors=SensorErrors(**errs))
    monkeypatch.setattr(_rk4, "load", lambda: None)
    py = simulate(maneuver_default(), p, 0.2, errors=SensorErrors(**errs))
    assert np.array_equal(c.beta, py.beta) and np.array_equal(c.phi, py.phi)


def _count_integrations(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    calls = [0]
    real = sensors._integrate_all

    def counting(*a: object, **k: object) -> np.ndarray:
        calls[0] += 1
        return real(*a, **k)

    monkeypatch.setattr(sensors, "_integrate_all", counting)
    return calls


def test_cache_hit_gives_the_same_angles_without_integrating(
        monkeypatch: pytest.MonkeyPatch) -> None:
    calls = _count_integrations(monkeypatch)
    errs = dict(noise_rad=1e-5, bias_rad=1e-5, misalign_rad=1e-4, seed=3)
    first = simulate(maneuver_default(), Params(), 0.2, errors=SensorErrors(**errs))
    assert calls[0] == 1
    again = simulate(maneuver_default(), Params(), 0.2, errors=SensorErrors(**errs))
    assert calls[0] == 1  # a hit: nothing integrated
    assert np.array_equal(first.beta, again.beta) and np.array_equal(first.phi, again.phi)
    # the noise is drawn after the cache: one errors object gives fresh noise on each call,
    # exactly as without the cache
    e_on, e_off = SensorErrors(**errs), SensorErrors(**errs)
    on = [simulate(maneuver_default(), Params(), 0.2, errors=e_on).beta for _ in range(2)]
    monkeypatch.setenv("SINS_PLANT_CACHE", "0")
    off = [simulate(maneuver_default(), Params(), 0.2, errors=e_off).beta for _ in range(2)]
    assert np.array_equal(on[0], off[0]) and np.array_equal(on[1], off[1])
    assert not np.array_equal(on[0], on[1])


def _key(**over: object) -> str:
    base: dict[str, object] = dict(traj=maneuver_default(), params=Params(), duration_s=1.0,
                                   rate_hz=1000.0, substeps=10, warmup_s=1.0,
                                   env=SCENARIOS["maneuver"].env, misalign=None, n_steps=20000)
    base.update(over)
    return cache.key(**base)


def test_cache_key_changes_with_every_input(monkeypatch: pytest.MonkeyPatch) -> None:
    p = Params()
    p.Qco = np.array([0.0, 0.0, 1e-9])
    env = SCENARIOS["maneuver"].env
    env2 = type(env)(**{**vars(env), "lat_deg": env.lat_deg + 1e-9})
    traj2 = maneuver_default()
    a, w, ph = traj2.pitch[0]
    traj2.pitch[0] = (a * (1.0 + 1e-12), w, ph)
    variants = [_key(), _key(params=p), _key(duration_s=1.001), _key(rate_hz=500.0),
                _key(substeps=20), _key(warmup_s=0.5), _key(env=env2), _key(traj=traj2),
                _key(traj=SCENARIOS["vibration"].make()), _key(misalign=np.zeros((6, 3)))]
    assert len(set(variants)) == len(variants)
    assert _key() == _key()  # and a key is reproducible
    monkeypatch.setattr(cache, "_PLANT_DIGEST", [b"an edited plant"])
    assert _key() != variants[0]


def test_cache_refuses_a_trajectory_it_cannot_hash(monkeypatch: pytest.MonkeyPatch) -> None:
    """A trajectory class from outside the sim package (its code is not in the plant digest)
    is simulated without the cache."""

    class Outside(Maneuver):
        pass

    with pytest.raises(ValueError):
        _key(traj=Outside([], [], [], ([], [], [])))
    calls = _count_integrations(monkeypatch)
    simulate(Outside([], [], [], ([], [], [])), Params(), 0.05)
    simulate(Outside([], [], [], ([], [], [])), Params(), 0.05)
    assert calls[0] == 2


def _writer(args: tuple[str, str, int]) -> bool:
    d, k, n = args
    import os
    os.environ["SINS_CACHE_DIR"] = d
    got = cache.cached_arrays(k, lambda: {"a": np.arange(n, dtype=float)})
    return bool(np.array_equal(got["a"], np.arange(n, dtype=float)))


def test_two_processes_fill_one_entry(tmp_path: Path) -> None:
    d = str(tmp_path / "shared")
    with mp.get_context("spawn").Pool(2) as pool:
        ok = pool.map(_writer, [(d, "k" * 64, 2_000_000)] * 4)
    assert all(ok)
    files = sorted(p.name for p in (Path(d) / "plant").iterdir())
    assert files == ["k" * 64 + ".npz"]  # one whole entry, no temporary left


def test_a_damaged_entry_is_recomputed(tmp_path: Path) -> None:
    k = "d" * 64
    path = cache.cache_dir() / "plant" / f"{k}.npz"
    path.parent.mkdir(parents=True)
    path.write_bytes(b"not an npz")
    got = cache.cached_arrays(k, lambda: {"a": np.ones(3)})
    assert np.array_equal(got["a"], np.ones(3))
    assert np.array_equal(cache.cached_arrays(k, lambda: {"a": np.zeros(3)})["a"], np.ones(3))


def _forcing_cases() -> list[tuple[str, object, object]]:
    from sim import motion
    from sim.truth import Env
    m = motion.load(Path(__file__).resolve().parents[2] / "examples" / "motion.yaml")
    cases = [(name, sc.make(), sc.env) for name, sc in SCENARIOS.items() if sc.make is not None]
    return [*cases, ("motion.yaml", m.trajectory, m.env), ("motion.yaml flat", m.trajectory, Env())]


@pytest.mark.parametrize("case", _forcing_cases(), ids=lambda c: c[0])
def test_blockwise_forcing_equals_one_pass(case: tuple) -> None:
    """The forcing in blocks (odd-sized, so that block edges fall everywhere) is bit-identical to
    one body_inputs over all times, misalignment included; trajectories whose truth integrates
    over the whole grid are taken in one pass."""
    _, traj, env = case
    h, n = 1e-4, 3000
    t_half = -0.3 + 0.5 * h * np.arange(2 * n + 1)
    errs = SensorErrors(misalign_rad=1e-3, seed=7)
    one = sensors._forcing(Params(), *body_inputs(traj, t_half, env), errs)
    blocks = sensors.forcing(traj, Params(), t_half, env, errs, block=777)
    for a, b in zip(one, blocks, strict=True):
        assert all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(a, b, strict=True))
