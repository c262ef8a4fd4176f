"""Acceptance: a vehicle at rest on the rotating Earth. The angle files are made by the plant's
own Earth model (sim/earth.py, sim/rest.py: exact static-balance angles of the default sensors
for the Earth rate and the plumb line, 600 s at 100 Hz); `sins_replay --gravity earth
--earth-rotation on` must keep position within 1 m and attitude within 0.001 deg."""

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
    assert r["pos_max_m"] < (FIXED_REST_BOUND_M if build == "fixed" else 1.0)
    assert r["att_max_deg"] < 0.001
    lat, lon, alt, _ = SITES[site]
    # the lat, lon, h columns track the vehicle: here, the launch point (float: h to 0.5 m)
    assert np.abs(r["lat"] - np.radians(lat)).max() < 1e-6
    assert np.abs(r["lon"] - np.radians(lon)).max() < 1e-6
    assert np.abs(r["h"] - alt).max() < 1.0
