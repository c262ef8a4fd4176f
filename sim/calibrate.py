"""Instrument identification from rate-table and tilt runs (docs/calibration.md).

    python -m sim.calibrate --out PARAMS RUN.csv [RUN.csv ...]

Each run is a CSV at a constant rate with the header
t,wx,wy,wz,dwx,dwy,dwz,fx,fy,fz,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z: reference body rate,
angular acceleration and specific force (body axes), then the raw angles. Eq. (1)-(2) divided by
C (gyros) or ky (accelerometers) is fitted per instrument by nonlinear least squares: with
x = (y - bias) / (1 + scale) the pickoff inverted and v_inst = R(r) v_body the mounting,
  gyro:  (B/C) x'' + (b/C) x' + x + (Q/C)((wi^2 - wc^2) sin x cos x - wi wc cos 2x)
         + (H/C)(wc sin x + wi cos x) + (B/C) dw_g = 0,
  accel: (I/ky) x'' + (kd/ky) x' + x + (mL/ky)(Wi cos x + Wc sin x) + (I/ky) dw_g = 0.
Every term is smoothed by one Gaussian kernel g (sigma 5 ms), and the derivatives are taken on the
kernel, g' * x and g'' * x, never on the samples: the filtered equation is exact (integration by
parts), and the derivative noise that biases I/ky and kd/ky low is removed.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from . import __version__
from .params import AX_CR, AX_GIMBAL, AX_IN, InstrumentTerms, Params

HEADER = "t,wx,wy,wz,dwx,dwy,dwz,fx,fy,fz,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z".split(",")
SIGMA_S = 5e-3          # Gaussian kernel, s (truncated at 8 sigma: g'' sums to 0 to 1e-12)
DECIMATE_S = 5e-3       # residuals every 5 ms
AXES = "XYZ"
GYRO_NAMES = ["Q/C", "H/C", "B/C", "b/C", "bias", "scale", "mis_x", "mis_y", "mis_z"]
ACCEL_NAMES = ["mL/ky", "I/ky", "kd/ky", "bias", "scale", "mis_x", "mis_y", "mis_z"]
# What a parameter may be before the data are said not to determine it (1 sigma).
_BOUND = {"bias": 1e-3, "scale": 0.02, "mis_x": 5e-3, "mis_y": 5e-3, "mis_z": 5e-3}
_REL_BOUND = 0.2        # ratios: relative 1-sigma
STILL_WINDOW_S = 0.5    # a window in which the angle moves over fewer than STILL_QUANTA quanta
STILL_QUANTA = 8.0      # is "still": the quantiser is then only partly dithered by the noise
_ESSENTIAL = {"H/C": "rate about its input axis", "b/C": "oscillation (angular rate changing "
              "within ~0.1 s) about its input axis", "mL/ky": "specific force along its input "
              "axis (tilts)", "kd/ky": "a changing specific force or angular acceleration "
              "(oscillations, tilt moves)"}


class CalibrationError(ValueError):
    """A run that cannot be used, or runs that do not determine a parameter."""


@dataclass
class Run:
    path: Path
    h_s: float
    w: np.ndarray
    dw: np.ndarray
    f: np.ndarray
    beta: np.ndarray
    phi: np.ndarray


def read_run(path: Path) -> Run:
    """Parse and check one run; every problem is a CalibrationError naming the file."""
    try:
        text = path.read_text()
    except OSError as e:
        raise CalibrationError(f"{path}: cannot read: {e.strerror}") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise CalibrationError(f"{path}: empty file")
    head = [c.strip() for c in lines[0].split(",")]
    missing = [c for c in HEADER if c not in head]
    if missing:
        raise CalibrationError(f"{path}: header lacks column(s) {','.join(missing)} "
                               f"(expected {','.join(HEADER)})")
    cols = [head.index(c) for c in HEADER]
    try:
        d = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]], dtype=float)
    except ValueError as e:
        raise CalibrationError(f"{path}: a row is not numbers: {e}") from None
    if d.ndim != 2 or d.shape[0] == 0 or d.shape[1] != len(head):
        raise CalibrationError(f"{path}: rows must have the header's {len(head)} fields")
    d = d[:, cols]
    bad = np.argwhere(~np.isfinite(d))
    if bad.size:
        r, c = bad[0]
        raise CalibrationError(f"{path}: non-finite {HEADER[c]} in data row {r + 1}")
    dt = np.diff(d[:, 0])
    if dt.size < 2 or not np.median(dt) > 0:
        raise CalibrationError(f"{path}: t must increase at a constant rate")
    h = float(np.median(dt))
    if np.max(np.abs(dt - h)) > 0.01 * h:
        k = int(np.argmax(np.abs(dt - h)))
        raise CalibrationError(f"{path}: not a constant rate: step {dt[k]:.6g} s at data row "
                               f"{k + 2} against {h:.6g} s")
    if not 200.0 <= 1.0 / h <= 20000.0:
        raise CalibrationError(f"{path}: rate {1 / h:.6g} Hz outside 200..20000 Hz (the kernel "
                               f"of {SIGMA_S * 1e3:g} ms needs it)")
    n_min = 2 * _half(h) + 1 + 10
    if d.shape[0] < n_min:
        raise CalibrationError(f"{path}: {d.shape[0]} rows, at least {n_min} needed")
    return Run(path, h, d[:, 1:4], d[:, 4:7], d[:, 7:10], d[:, 10:13], d[:, 13:16])


def _half(h: float) -> int:
    return int(np.ceil(8.0 * SIGMA_S / h))


def _kernels(h: float) -> np.ndarray:
    """Rows g, g', g'' at the window offsets: F(z)(t) = sum g(t - s_j) z(s_j) h, F(z') with g',
    F(z'') with g'' (integration by parts; the window's sample k is at s = t + k h)."""
    half = _half(h)
    u = -np.arange(-half, half + 1) * h   # t - s
    s2 = SIGMA_S**2
    g = np.exp(-u * u / (2 * s2)) / np.sqrt(2 * np.pi * s2) * h
    return np.stack([g, -u / s2 * g, (u * u / s2**2 - 1 / s2) * g])


class _Filtered:
    """One run's series for one instrument, filtered at the decimated centres."""

    def __init__(self, run: Run, n: int):
        self.run, self.n, self.i = run, n, n % 3
        self.y = (run.beta if n < 3 else run.phi)[:, AX_GIMBAL[self.i]]
        self.K = _kernels(run.h_s)
        self.dec = max(1, round(DECIMATE_S / run.h_s))
        self.Ky = self.filt(self.y[:, None])  # (M, 1) each for g, g', g''

    def filt(self, z: np.ndarray, order: int = 0) -> np.ndarray:
        win = sliding_window_view(z, self.K.shape[1], axis=0)[::self.dec]  # (M, k, L)
        return win @ self.K[order]

    def residual(self, th: np.ndarray) -> np.ndarray:
        i, run = self.i, self.run
        bias, scale, rv = th[-5], th[-4], th[-3:]
        rot = Rotation.from_rotvec(rv).as_matrix()
        x = (self.y - bias) / (1.0 + scale)
        s, c = np.sin(x), np.cos(x)
        if self.n < 3:
            q, hc, bc, dc = th[:4]
            w, dw = run.w @ rot.T, run.dw @ rot.T
            wi, wc, dg = w[:, AX_IN[i]], w[:, AX_CR[i]], dw[:, AX_GIMBAL[i]]
            terms = np.column_stack([x, (wi * wi - wc * wc) * s * c - wi * wc * (c * c - s * s),
                                     wc * s + wi * c, dg])
            F = self.filt(terms)
            F1, F2 = self.filt(x[:, None], 1)[:, 0], self.filt(x[:, None], 2)[:, 0]
            return bc * (F2 + F[:, 3]) + dc * F1 + F[:, 0] + q * F[:, 1] + hc * F[:, 2]
        ml, ik, dk = th[:3]
        f, dw = run.f @ rot.T, run.dw @ rot.T
        fi, fc, dg = f[:, AX_IN[i]], f[:, AX_CR[i]], dw[:, AX_GIMBAL[i]]
        F = self.filt(np.column_stack([x, fi * c + fc * s, dg]))
        F1, F2 = self.filt(x[:, None], 1)[:, 0], self.filt(x[:, None], 2)[:, 0]
        return ik * (F2 + F[:, 2]) + dk * F1 + F[:, 0] + ml * F[:, 1]


@dataclass
class InstrumentFit:
    label: str
    names: list[str]
    value: np.ndarray
    sigma: np.ndarray            # nan where fixed
    fixed: dict[str, str]        # name -> why
    rank: int
    n_params: int
    correlated: list[tuple[str, str, float]]
    rms_rad: float
    residuals: list[np.ndarray] = field(default_factory=list)
    quantum_rad: float | None = None       # the angle's quantiser step, None if not quantised
    still: dict[str, float] = field(default_factory=dict)  # run -> fraction of time still


def quantum_of(y: np.ndarray) -> float | None:
    """The quantiser step of a sampled angle: the smallest step between its distinct values, if
    (almost) every sample is a whole number of it from the first; None for unquantised data."""
    u = np.unique(y)
    if u.size < 2:
        return None
    q = float(np.min(np.diff(u)))
    k = (y - y[0]) / q
    if q <= 0 or not np.mean(np.abs(k - np.round(k)) < 1e-3) > 0.99:
        return None
    return q


def still_fraction(y: np.ndarray, h_s: float, q: float) -> float:
    """Fraction of the run in STILL_WINDOW_S windows over which y spans < STILL_QUANTA q."""
    n = max(2, round(STILL_WINDOW_S / h_s))
    if y.size < n:
        return float(np.ptp(y) < STILL_QUANTA * q)
    win = y[: y.size // n * n].reshape(-1, n)
    return float(np.mean(np.ptp(win, axis=1) < STILL_QUANTA * q))


def _label(n: int) -> str:
    i = n % 3
    kind = "gyro" if n < 3 else "accelerometer"
    ang = ("beta_" if n < 3 else "phi_") + "xyz"[AX_GIMBAL[i]]
    return f"{kind} {i + 1} (input {AXES[AX_IN[i]]}, cross {AXES[AX_CR[i]]}, angle {ang})"


def _nominal(n: int, p: Params) -> tuple[list[str], np.ndarray, np.ndarray]:
    i = n % 3
    if n < 3:
        base = np.array([p.Q[i] / p.C[i], p.H[i] / p.C[i], p.B[i] / p.C[i], p.b[i] / p.C[i],
                         0.0, 0.0, 0.0, 0.0, 0.0])
        names = GYRO_NAMES
    else:
        base = np.array([p.m[i] * p.L[i] / p.ky[i], p.I[i] / p.ky[i], p.kd[i] / p.ky[i],
                         0.0, 0.0, 0.0, 0.0, 0.0])
        names = ACCEL_NAMES
    scale = np.array([abs(b) * 0.05 if nm in ("Q/C", "H/C", "B/C", "b/C", "mL/ky", "I/ky",
                                               "kd/ky") else {"bias": 1e-4, "scale": 1e-2}.get(
        nm, 1e-3) for nm, b in zip(names, base, strict=True)])
    return names, base, scale


def _autocorr_factor(r: np.ndarray, lags: int = 20) -> float:
    """1 + 2 sum of the residuals' autocorrelation (the filtered residuals are not white)."""
    r = r - r.mean()
    v = float(r @ r)
    if v <= 0 or r.size < 4 * lags:
        return 1.0
    rho = np.array([float(r[:-k] @ r[k:]) / v for k in range(1, lags + 1)])
    return max(1.0, 1.0 + 2.0 * float(rho.sum()))


def fit_instrument(runs: list[Run], n: int, p: Params) -> InstrumentFit:
    names, base, scl = _nominal(n, p)
    data = [_Filtered(r, n) for r in runs]
    free = np.ones(len(names), bool)
    fixed: dict[str, str] = {}
    u = np.zeros(len(names))

    def theta(uf: np.ndarray) -> np.ndarray:
        uu = np.zeros(len(names))
        uu[free] = uf
        return base + scl * uu

    def res(uf: np.ndarray) -> np.ndarray:
        th = theta(uf)
        return np.concatenate([d.residual(th) for d in data])

    for _ in range(len(names)):
        sol = least_squares(res, u[free], method="trf", x_scale=1.0, xtol=1e-12, ftol=1e-12,
                            gtol=1e-12, max_nfev=200)
        u[free] = sol.x
        J = sol.jac
        norms = np.linalg.norm(J, axis=0)
        names_free = [nm for nm, fr in zip(names, free, strict=True) if fr]
        if np.any(norms == 0):
            k = int(np.argmin(norms))
            free[names.index(names_free[k])] = False
            fixed[names_free[k]] = "no effect on the residuals (not excited)"
            u[~free] = 0.0
            continue
        Jn = J / norms
        _, sv, vt = np.linalg.svd(Jn, full_matrices=False)
        if sv[-1] < 1e-7 * sv[0]:  # rank deficient: fix the parameter of the null direction
            k = int(np.argmax(np.abs(vt[-1])))
            free[names.index(names_free[k])] = False
            fixed[names_free[k]] = f"not separable (singular value {sv[-1] / sv[0]:.1e})"
            u[~free] = 0.0
            continue
        r = sol.fun
        dof = max(1, r.size - J.shape[1])
        tau = _autocorr_factor(r)
        cov_u = np.linalg.inv(Jn.T @ Jn) / np.outer(norms, norms) * (r @ r) / dof * tau
        sig_th = np.sqrt(np.diag(cov_u)) * scl[free]
        th = theta(u[free])
        worst, worst_k = 0.0, -1
        for k, nm in enumerate(names_free):
            bound = _BOUND.get(nm, _REL_BOUND * abs(base[names.index(nm)]))
            if sig_th[k] / bound > max(1.0, worst):
                worst, worst_k = sig_th[k] / bound, k
        if worst_k >= 0:
            nm = names_free[worst_k]
            free[names.index(nm)] = False
            fixed[nm] = f"1-sigma {sig_th[worst_k]:.2g} too large"
            u[~free] = 0.0
            continue
        sigma = np.full(len(names), np.nan)
        sigma[free] = sig_th
        with np.errstate(invalid="ignore", divide="ignore"):
            corr = cov_u / np.sqrt(np.outer(np.diag(cov_u), np.diag(cov_u)))
        pairs = [(names_free[a], names_free[b], float(corr[a, b]))
                 for a in range(len(names_free)) for b in range(a + 1, len(names_free))
                 if abs(corr[a, b]) > 0.9]
        offs = np.cumsum([0] + [d.residual(th).size for d in data])
        qs = [qd for qd in (quantum_of(d.y) for d in data) if qd is not None]
        q = min(qs) if qs else None
        still = {} if q is None else {d.run.path.name: still_fraction(d.y, d.run.h_s, q)
                                      for d in data}
        return InstrumentFit(_label(n), names, th, sigma, fixed, int(np.sum(sv > 1e-7 * sv[0])),
                             len(names), pairs, float(np.sqrt(np.mean(r * r))),
                             [r[offs[j]:offs[j + 1]] for j in range(len(data))], q,
                             {k: v for k, v in still.items() if v > 0})
    raise CalibrationError("unreachable: every parameter fixed")


@dataclass
class Result:
    fits: list[InstrumentFit]
    params: Params                 # identified ratios times nominal C and ky
    terms: InstrumentTerms
    params_folded: Params          # the pickoff scale folded into H/C, Q/C and mL/ky
    runs: list[Path]


def calibrate(paths: list[Path], nominal: Params | None = None) -> Result:
    p0 = nominal or Params()
    runs = [read_run(Path(pa)) for pa in paths]
    fits = [fit_instrument(runs, n, p0) for n in range(6)]
    files = ", ".join(str(r.path) for r in runs)
    for n, ft in enumerate(fits):
        for nm, what in _ESSENTIAL.items():
            if nm in ft.fixed:
                i = n % 3
                raise CalibrationError(
                    f"{files}: {ft.label}: {nm} is not determined ({ft.fixed[nm]}); the runs "
                    f"need {what} ({AXES[AX_IN[i]]})")
    p, pf, t = Params(), Params(), InstrumentTerms()
    for n, ft in enumerate(fits):
        i, v = n % 3, dict(zip(ft.names, ft.value, strict=True))
        mis = np.array([v["mis_x"], v["mis_y"], v["mis_z"]])
        sc = v["scale"]
        if n < 3:
            for q, (a, b) in (("Q", ("Q/C", 1 + sc)), ("H", ("H/C", 1 + sc)), ("B", ("B/C", 1)),
                              ("b", ("b/C", 1))):
                getattr(p, q)[i] = v[a] * p0.C[i]
                getattr(pf, q)[i] = v[a] * p0.C[i] * b
            t.gbias[i], t.gscale[i], t.gmis[i] = v["bias"], sc, mis
        else:
            p.m[i] = v["mL/ky"] * p0.ky[i] / p0.L[i]
            pf.m[i] = p.m[i] * (1 + sc)
            for q, a in (("I", "I/ky"), ("kd", "kd/ky")):
                getattr(p, q)[i] = getattr(pf, q)[i] = v[a] * p0.ky[i]
            t.abias[i], t.ascale[i], t.amis[i] = v["bias"], sc, mis
    for q in (p, pf):
        q.C[:], q.ky[:], q.L[:], q.Qco[:] = p0.C, p0.ky, p0.L, p0.Qco
    return Result(fits, p, t, pf, [r.path for r in runs])


def report_md(res: Result, plot: Path | None = None) -> str:
    out = [f"# Instrument calibration ({len(res.runs)} runs)", "",
           "Runs: " + ", ".join(f"`{p.name}`" for p in res.runs), "",
           "| instrument | parameter | estimate | 1-sigma | note |", "|---|---|---|---|---|"]
    for ft in res.fits:
        for k, nm in enumerate(ft.names):
            note = ("fixed at nominal: " + ft.fixed[nm]) if nm in ft.fixed else ""
            sig = "" if np.isnan(ft.sigma[k]) else f"{ft.sigma[k]:.3g}"
            out.append(f"| {ft.label} | {nm} | {ft.value[k]:.9g} | {sig} | {note} |")
    out += ["", "## What the data determine", ""]
    for ft in res.fits:
        fx = ", ".join(ft.fixed) or "none"
        cor = "; ".join(f"{a}~{b} {c:+.3f}" for a, b, c in ft.correlated) or "none above 0.9"
        out.append(f"- {ft.label}: rank {ft.rank} of {ft.n_params - len(ft.fixed)} fitted "
                   f"({ft.n_params} in the model; fixed: {fx}); correlations: {cor}; residual "
                   f"RMS {ft.rms_rad:.3g} rad")
    out += ["", "The pickoff scale and H/C (mL/ky) are separated only by the second-order terms "
            "(cross rate times angle, cos x): where the data do not separate them the scale is "
            "fixed at 0 and H/C carries (1 + scale) H/C. The physical-only params file (for a "
            "replay without the instrument keys) folds the identified scale into Q/C, H/C and "
            "mL/ky the same way, which is what an uncorrected pickoff needs to first order.", "",
            "The 1-sigma values are statistical. Where a quantised angle sits still (it moves over "
            f"fewer than {STILL_QUANTA:g} quanta in {STILL_WINDOW_S:g} s: constant-rate spins, "
            "dwells, an instrument whose inputs do not change) noise of a fraction of a quantum "
            "does not dither the quantiser, and the offsets and misalignment carry a systematic "
            "error of up to ~0.1 quantum that the 1-sigma does not include (docs/calibration.md). "
            "A slow wobble on such runs (as in sim/table.py) removes it."]
    still = [(ft, ", ".join(f"`{r}` {100 * v:.0f}%" for r, v in ft.still.items() if v >= 0.05))
             for ft in res.fits]
    if any(txt for _, txt in still):
        out += ["", "**Warning: still stretches.** The offsets and misalignment of these "
                "instruments may be off by more than their 1-sigma (the share of each run in "
                "which the angle sits still):", ""]
        out += [f"- {ft.label}, quantum {ft.quantum_rad:.3g} rad: {txt}" for ft, txt in still
                if txt]
    if plot is not None:
        out += ["", f"![residuals]({plot.name})"]
    return "\n".join(out) + "\n"


def plot_residuals(res: Result, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(6, 1, figsize=(10, 12), sharex=True)
    for ax, ft in zip(axs, res.fits, strict=True):
        start = 0
        for j, r in enumerate(ft.residuals):
            ax.plot(np.arange(start, start + r.size), r, lw=0.5, label=res.runs[j].stem)
            start += r.size
        ax.set_ylabel("rad")
        ax.set_title(f"{ft.label}: residual RMS {ft.rms_rad:.2g} rad", fontsize=8)
    axs[-1].set_xlabel("residual index (runs one after another, every 5 ms)")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="sins-calibrate", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="Method, contract and figures: docs/calibration.md")
    ap.add_argument("runs", nargs="+", type=Path, metavar="RUN.csv")
    ap.add_argument("--out", type=Path, required=True, help="the --params file to write")
    ap.add_argument("--physical-only", action="store_true",
                    help="write only the physical keys (Q..Qco), the pickoff scale folded into "
                         "the ratios: for a replay that does not accept the instrument keys")
    ap.add_argument("--report", type=Path, help="Markdown report (default: OUT.md)")
    ap.add_argument("--plot", type=Path, help="residual plot PNG (default: OUT_residuals.png)")
    ap.add_argument("-V", "--version", action="version", version=f"%(prog)s {__version__}")
    a = ap.parse_args(argv)
    try:
        res = calibrate(a.runs)
    except CalibrationError as e:
        print(f"sins-calibrate: error: {e}", file=sys.stderr)
        return 2
    if a.physical_only:
        res.params_folded.write(a.out)
    else:
        res.params.write(a.out, res.terms)
    plot = a.plot or a.out.with_name(a.out.stem + "_residuals.png")
    plot_residuals(res, plot)
    (a.report or a.out.with_name(a.out.name + ".md")).write_text(report_md(res, plot))
    print(f"wrote {a.out}, {plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
