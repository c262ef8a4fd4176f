"""Acceptance: a vehicle at rest on the rotating Earth. The angle files are made by the plant's
own Earth model (sim/earth.py, sim/rest.py: exact static-balance angles of the default sensors
for the Earth rate and the plumb line, 600 s at 100 Hz); `sins_replay --gravity earth
--earth-rotation on` must keep position and attitude within the bounds of each build (REST_BOUNDS:
double 1e-6 m and 1e-12 deg, float 1 m and 1e-6 deg, fixed 10.4 m and 1e-3 deg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim.evaluate import attitude_error_rad, run_replay
from sim.rest import rest_log
from sim.truth import still

SITES = {  # lat, lon (deg), altitude (m), azimuth (deg)
    "default 50N 36.25E": (50.0, 36.25, 0.0, 0.0),
    "33.9S 151.2E 500 m az 30": (-33.9, 151.2, 500.0, 30.0),
}


# The fixed build rounds beta to 2^-28 rad (x C/H: 2.2e-8 rad/s) and omega to 2^-26 rad/s, so a
# constant rate is misread by up to 3.0e-8 rad/s a axis; the tilt this builds up misprojects
# gravity: g dw t^3 / 6 = 10.4 m at 600 s. Its bound is that of its formats (docs/fixed-point.md).
FIXED_REST_BOUND_M = 9.80665 * (0.5 * 2.0**-28 * 2.8 / 0.237 + 0.5 * 2.0**-26) * 600.0**3 / 6.0

# Bounds per build: max |R| (m), attitude (deg), lat and lon (rad), h (m); measured on the
# reference commit 7c53dfa over both sites and both models (worst case).
REST_BOUNDS = {
    # double: |R| measured 0 (below the output's %.6f), so the bound is that resolution, 1e-6 m;
    # attitude 5.6e-14 deg, bound 1e-12 (18x: the atan2 of M's elements, a few ulp each);
    # lat/lon 4.6e-12 rad (the %.12g column's rounding), 5x; h 0 (%.4f), bound the resolution
    "double": (1e-6, 1e-12, 2.5e-11, 1e-4),
    # float: |R| 0.557 m, 1 m (1.8x: the float accumulators' 2^-24 on R of the Earth per step);
    # attitude 2.2e-7 deg, bound 1e-6 (4.6x); lat/lon 1.2e-7 rad, 5x; h 0.5 m (float's ulp at
    # 6.4e6 m, 0.5 m: the radius minus the surface radius), bound 1 m (2 ulp)
    "float": (1.0, 1e-6, 6e-7, 1.0),
    # fixed: |R| 5.98 m against its formats' bound FIXED_REST_BOUND_M (10.4 m, derived above);
    # attitude 6.4e-4 deg, bound 1e-3 (1.6x: the same misread rate, w t at 600 s); lat/lon
    # 8.4e-7 rad, bound 4.2e-6 (5x); h 0.078 m, bound 0.4 m (5x)
    "fixed": (FIXED_REST_BOUND_M, 1e-3, 4.2e-6, 0.4),
}


def _rest_run(binary: Path, site: tuple[float, float, float, float], model: str) -> dict:
    lat, lon, alt, az = site
    log = rest_log(np.radians(lat), np.radians(lon), alt, np.radians(az))
    rest = still()
    sol = run_replay(
        binary,
        log,
        rest,
        model,
        [
            "--gravity",
            "earth",
            "--earth-rotation",
            "on",
            "--lat",
            str(lat),
            "--lon",
            str(lon),
            "--alt",
            str(alt),
            "--azimuth",
            str(az),
        ],
    )
    pos = np.sqrt(sol["x"] ** 2 + sol["y"] ** 2 + sol["z"] ** 2)
    att = attitude_error_rad(rest, sol["t"], sol["pitch"], sol["yaw"], sol["roll"])
    return {
        "pos_max_m": float(pos.max()),
        "att_max_deg": float(np.degrees(att.max())),
        "rows": int(sol["t"].size),
        "lat": sol["lat"],
        "lon": sol["lon"],
        "h": sol["h"],
    }


@pytest.mark.parametrize("site", list(SITES))
@pytest.mark.parametrize("model", ["static", "dynamic"])
@pytest.mark.parametrize("build", ["double", "float", "fixed"])
def test_at_rest_stays_put(replay_bins: dict[str, Path], site: str, model: str, build: str) -> None:
    r = _rest_run(replay_bins[build], SITES[site], model)
    print(
        f"{site} {model} {build}: max |R| {r['pos_max_m']:.3g} m, "
        f"attitude {r['att_max_deg']:.3g} deg"
    )
    assert r["rows"] == 60001
    pos_b, att_b, ll_b, h_b = REST_BOUNDS[build]
    assert r["pos_max_m"] <= pos_b
    assert r["att_max_deg"] <= att_b
    lat, lon, alt, _ = SITES[site]
    # the lat, lon, h columns track the vehicle: here, the launch point
    assert np.abs(r["lat"] - np.radians(lat)).max() <= ll_b
    assert np.abs(r["lon"] - np.radians(lon)).max() <= ll_b
    assert np.abs(r["h"] - alt).max() <= h_b
