"""Your own trajectory in about 20 lines: fly it, simulate the instruments, replay it through the
C core (build/host/sins_replay: run `make` first, or set SINS_REPLAY), and measure the errors.

    python examples/own_trajectory.py [seconds]
"""

import sys

from sim import api
from sim.truth import Env, Maneuver

# A weave: pitch and roll harmonics (amplitude rad, rad/s, phase rad), launch-frame accelerations.
traj = Maneuver(pitch=[(0.15, 0.8, 0.0)], yaw=[(0.3, 0.4, 0.0)], roll=[(0.4, 1.2, 0.5)],
                accel=([(2.0, 0.5, 0.0)], [(0.5, 0.9, 1.0)], [(1.0, 0.7, 0.3)]),
                vel0=(15.0, 0.0, 0.0))
env = Env(gravity="flat", rotation=False)          # or Env(gravity="earth", rotation=True)
seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0

log = api.instruments(traj, seconds, rate_hz=1000.0, env=env)      # the six angles, eq. (1)-(2)
for model in ("linear", "static", "dynamic"):
    err = api.evaluate(api.replay(log, traj, env, model=model), traj, env)
    print(f"{model:8} position error {err.pos_err_end_m:10.4f} m, "
          f"attitude error max {err.att_err_max_deg:.5f} deg after {seconds:g} s")
