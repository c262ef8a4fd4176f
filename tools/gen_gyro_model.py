#!/usr/bin/env python3
"""Derive the gyro balance of eq. (1) symbolically and generate its C residual and Jacobian.

Writes
  firmware/nav/sins_gyro_model_gen.h  - residual r, its partials and its exact second-order
                                        remainder, used by the Newton/chord solve;
  firmware/nav/fixed/sins_q_gyro_jac_gen.h - the fixed-point core's Jacobian rows, the same
                                        partials over H, in the integer operations of sins_q.c;
  tests/unit/gyro_model_vectors.h     - random test points with residual and partials evaluated
                                        by the derivation at 30 digits, for the C test to compare.

`python tools/gen_gyro_model.py --check` exits 1 when either committed file is stale.
"""

from __future__ import annotations

import argparse
import random
import sys
from pathlib import Path

import sympy as sp
from sympy.printing.c import C99CodePrinter

ROOT = Path(__file__).resolve().parent.parent
GEN_H = ROOT / "firmware" / "nav" / "sins_gyro_model_gen.h"
GEN_Q_H = ROOT / "firmware" / "nav" / "fixed" / "sins_q_gyro_jac_gen.h"
VEC_H = ROOT / "tests" / "unit" / "gyro_model_vectors.h"

# Instrument parameters (docs/conventions.md): Q, H, C, B, b of one gyro.
Q, H, C, B, b = sp.symbols("Q H C B b", positive=True)
beta, beta_d, beta_dd = sp.symbols("beta beta_d beta_dd", real=True)
w_in, w_cr, wdot = sp.symbols("w_in w_cr wdot", real=True)
s, c, c2 = sp.symbols("s c c2", real=True)

# Eq. (1), one instrument, everything moved to the left-hand side:
#   B beta'' + b beta' + C beta + Q((w_in^2 - w_cr^2) sin b cos b - w_in w_cr cos 2b)
#   + H (w_cr sin b + w_in cos b) + B domega_axis = 0
# w_in: the input axis (cos term), w_cr: the cross axis (sin term), wdot: the gimbal axis.
RESIDUAL = (
    B * beta_dd
    + b * beta_d
    + C * beta
    + Q * ((w_in**2 - w_cr**2) * sp.sin(beta) * sp.cos(beta) - w_in * w_cr * sp.cos(2 * beta))
    + H * (w_cr * sp.sin(beta) + w_in * sp.cos(beta))
    + B * wdot
)
UNKNOWNS = (w_in, w_cr, wdot)
# A step (d_in, d_cr, d_wdot) of the unknowns, and the remainder's two coefficients.
d_in, d_cr, d_wdot = sp.symbols("d_in d_cr d_wdot", real=True)
k2, k11 = sp.symbols("k2 k11", real=True)
TRIG = {sp.sin(beta): s, sp.cos(beta): c, sp.cos(2 * beta): c2}


class _Printer(C99CodePrinter):
    """C99 printer that writes small integer powers as products and parameters as p->X."""

    def _print_Pow(self, expr: sp.Pow) -> str:
        if expr.exp == 2:
            base = self._print(expr.base)
            return f"({base}*{base})"
        return super()._print_Pow(expr)

    def _print_Symbol(self, expr: sp.Symbol) -> str:
        if expr.name in ("Q", "H", "C", "B", "b"):
            return f"p->{expr.name}"
        return super()._print_Symbol(expr)


def derivation() -> tuple[sp.Expr, list[sp.Expr]]:
    """Residual and its partials with respect to (w_in, w_cr, wdot), trig factored out."""
    r = RESIDUAL.subs(TRIG)
    partials = [sp.expand(sp.diff(RESIDUAL, u)).subs(TRIG) for u in UNKNOWNS]
    return sp.collect(sp.expand(r), [Q, H]), [sp.collect(d, [Q, H]) for d in partials]


def remainder(residual: sp.Expr = RESIDUAL) -> sp.Expr:
    """r(w + d) - r(w) - J(w) d, expanded: the residual's exact remainder past its linear part."""
    step = {w_in: w_in + d_in, w_cr: w_cr + d_cr, wdot: wdot + d_wdot}
    lin = sum(sp.diff(residual, u) * du for u, du in zip(UNKNOWNS, (d_in, d_cr, d_wdot),
                                                         strict=True))
    return sp.expand(sp.expand(residual.subs(step, simultaneous=True) - residual - lin)
                     .subs(TRIG))


def remainder_coefficients(residual: sp.Expr = RESIDUAL) -> tuple[sp.Expr, sp.Expr]:
    """(k2, k11) with remainder = k2 (d_in^2 - d_cr^2) + k11 d_in d_cr, the residual being of
    degree 2 in the rates and linear in wdot. Raises if the derivation does not have that form:
    the remainder depends on the step alone (not on w, wdot, the angle's derivatives) and its
    d_cr^2 coefficient is -k2."""
    rem = remainder(residual)
    if rem.free_symbols & {w_in, w_cr, wdot, d_wdot, beta_d, beta_dd}:
        raise ValueError(f"remainder not a function of the rate step alone: {rem}")
    poly = sp.Poly(rem, d_in, d_cr)
    if any(sum(m) != 2 for m in poly.monoms()):
        raise ValueError(f"remainder not a quadratic form in the step: {rem}")
    c20, c02, c11 = (poly.coeff_monomial(m) for m in (d_in**2, d_cr**2, d_in * d_cr))
    if sp.expand(c20 + c02) != 0:
        raise ValueError(f"remainder's squares not k2 (d_in^2 - d_cr^2): {rem}")
    form = k2 * (d_in - d_cr) * (d_in + d_cr) + k11 * d_in * d_cr
    if sp.expand(form.subs({k2: c20, k11: c11}) - rem) != 0:
        raise ValueError("remainder's factored form differs from the derivation")
    return sp.factor(c20), sp.factor(c11)


def factored_forms() -> list[sp.Expr]:
    """The residual and its partials written with the remainder's coefficients k2, k11 (its
    quadratic part: k2 (w_in - w_cr)(w_in + w_cr) + k11 w_in w_cr) and the common factors
    taken out, so that one gyro's row costs fewer operations; each is checked against the
    derivation. Raises if one differs."""
    c20, c11 = remainder_coefficients()
    forms = [
        B * (beta_dd + wdot) + C * beta + b * beta_d + H * (c * w_in + s * w_cr)
        + k2 * (w_in - w_cr) * (w_in + w_cr) + k11 * w_cr * w_in,
        H * c + 2 * k2 * w_in + k11 * w_cr,
        H * s - 2 * k2 * w_cr + k11 * w_in,
        B,
    ]
    r, partials = derivation()
    for form, derived in zip(forms, [r, *partials], strict=True):
        if sp.expand(form.subs({k2: c20, k11: c11}) - derived) != 0:
            raise ValueError(f"factored form {form} differs from the derivation {derived}")
    return forms


def gen_header() -> str:
    pr = _Printer()
    names = ["*r", "*dr_dwin", "*dr_dwcr", "*dr_dwdot"]
    body = "\n".join(f"    {n} = {pr.doprint(e)};"
                     for n, e in zip(names, factored_forms(), strict=True))
    c20, c11 = remainder_coefficients()
    rem_coef = f"    *k2 = {pr.doprint(c20)};\n    *k11 = {pr.doprint(c11)};"
    return f"""/*
 * sins_gyro_model_gen.h - GENERATED by tools/gen_gyro_model.py from the SymPy derivation of
 * eq. (1); do not edit (make gen regenerates it, and a test fails when it is stale).
 *
 * Residual of one gyro's balance, eq. (1) with every term on the left, and its partial
 * derivatives with respect to the input-axis rate w_in, the cross-axis rate w_cr and the
 * gimbal-axis angular acceleration wdot. s, c, c2 = sin(beta), cos(beta), cos(2 beta).
 * Cost: about 25 flops with the remainder's coefficients; no branches.
 *
 * The residual is of degree 2 in (w_in, w_cr) and linear in wdot, so for a step (d_in, d_cr,
 * d_wdot) of the unknowns, exactly (the generator checks it symbolically):
 *   r(w + d) = r(w) + dr_dwin d_in + dr_dwcr d_cr + dr_dwdot d_wdot + R(d),
 *   R(d) = k2 (d_in - d_cr) (d_in + d_cr) + k11 d_in d_cr,
 * the remainder independent of w, wdot and the angle's derivatives (the Newton solve's chord
 * iterations, sins_inversion.c).
 */
#ifndef SINS_GYRO_MODEL_GEN_H
#define SINS_GYRO_MODEL_GEN_H

#include "sins.h"

/* The remainder's coefficients of one gyro at its angle: k2 (of d_in^2, minus that of d_cr^2)
 * and k11 (of d_in d_cr); also the residual's quadratic part in the rates. */
static inline void sins_gyro_remainder_coef(const sins_gyro_param_t *p, sins_real_t s,
                                            sins_real_t c, sins_real_t c2, sins_real_t *k2,
                                            sins_real_t *k11)
{{
{rem_coef}
}}

/* The residual and its partials given the remainder's coefficients (sins_gyro_remainder_coef):
 * the derivation with its common factors taken out (the generator checks the forms). */
static inline void sins_gyro_residual_jac_k(const sins_gyro_param_t *p, sins_real_t beta,
                                            sins_real_t s, sins_real_t c, sins_real_t beta_d,
                                            sins_real_t beta_dd, sins_real_t w_in,
                                            sins_real_t w_cr, sins_real_t wdot, sins_real_t k2,
                                            sins_real_t k11, sins_real_t *r,
                                            sins_real_t *dr_dwin, sins_real_t *dr_dwcr,
                                            sins_real_t *dr_dwdot)
{{
{body}
}}

static inline void sins_gyro_residual_jac(const sins_gyro_param_t *p, sins_real_t beta,
                                          sins_real_t s, sins_real_t c, sins_real_t c2,
                                          sins_real_t beta_d, sins_real_t beta_dd,
                                          sins_real_t w_in, sins_real_t w_cr, sins_real_t wdot,
                                          sins_real_t *r, sins_real_t *dr_dwin,
                                          sins_real_t *dr_dwcr, sins_real_t *dr_dwdot)
{{
    sins_real_t k2, k11;
    sins_gyro_remainder_coef(p, s, c, c2, &k2, &k11);
    sins_gyro_residual_jac_k(p, beta, s, c, beta_d, beta_dd, w_in, w_cr, wdot, k2, k11, r,
                             dr_dwin, dr_dwcr, dr_dwdot);
}}

/* R(d) = r(w + d) - r(w) - J(w) d: 5 flops. */
static inline sins_real_t sins_gyro_remainder(sins_real_t k2, sins_real_t k11, sins_real_t d_in,
                                              sins_real_t d_cr)
{{
    return {pr.doprint(k2 * (d_in - d_cr) * (d_in + d_cr) + k11 * d_in * d_cr)};
}}

#endif /* SINS_GYRO_MODEL_GEN_H */
"""


def _q_term(coef: sp.Expr, trig: sp.Symbol, rate: sp.Symbol) -> str:
    """One term coef * trig * rate of a Jacobian entry in the fixed core's operations: the
    product of a Q30 trig value and a rate, rounded once (q_mul ... 30), times an integer."""
    if not (coef.is_Integer and trig.name in ("cs", "c2") and rate.name in ("wi", "wc")):
        raise ValueError(f"term {coef}*{trig}*{rate}: not of the fixed core's form")
    k = int(coef)
    mul = f"q_mul({trig.name}, {rate.name}, 30)"
    return mul if k == 1 else f"-{mul}" if k == -1 else f"{k} * {mul}"


def gen_q_header() -> str:
    """The fixed core's Jacobian rows dr/dw_in and dr/dw_cr of eq. (1) over H (the fixed core
    solves the balance divided by H): c + Q/H (...) and s + Q/H (...), the Q/H factors as sums
    of integer multiples of (trig * rate) products, taken from the derivation above."""
    cs, wi, wc = sp.symbols("cs wi wc", real=True)
    _, partials = derivation()
    sub = {w_in: wi, w_cr: wc}
    out = {}
    for name, d, lead in (("din", partials[0], c), ("dcr", partials[1], s)):
        e = sp.expand(sp.expand(d / H).subs(sub).subs(s * c, cs))
        rest = sp.expand(sp.expand(e - lead) * H / Q)  # the leading c (or s): H cos b / H
        if rest.has(H) or rest.has(Q) or rest.has(s) or rest.has(c):
            raise ValueError(f"{name}: unexpected form {e}")
        poly = sp.Poly(rest, cs, c2, wi, wc)
        terms = []
        for (e_cs, e_c2, e_wi, e_wc), coef in poly.terms():
            trig = cs if e_cs else c2
            rate = wi if e_wi else wc
            if e_cs + e_c2 != 1 or e_wi + e_wc != 1:
                raise ValueError(f"{name}: term not linear in one trig and one rate")
            terms.append(_q_term(sp.Integer(coef), trig, rate))
        out[name] = " + ".join(terms).replace("+ -", "- ")
    return f"""/*
 * sins_q_gyro_jac_gen.h - GENERATED by tools/gen_gyro_model.py from the SymPy derivation of
 * eq. (1) (the same as sins_gyro_model_gen.h); do not edit (make gen, make gen-check).
 *
 * The fixed-point core's Jacobian rows of one gyro's balance over H:
 *   dr/dw_in = c + Q/H ({out["din"]}),
 *   dr/dw_cr = s + Q/H ({out["dcr"]}),
 * with cs = cos b sin b and c2 = cos 2b in Q30, wi, wc the input and cross-axis rates, kQ = Q/H.
 * Each trig * rate product is rounded once (q_mul ... 30); the sums are exact.
 */
#ifndef SINS_Q_GYRO_JAC_GEN_H
#define SINS_Q_GYRO_JAC_GEN_H

#include "sins_q.h"
#include "sins_qmath.h"

static inline void sins_q_gyro_jac(int32_t c, int32_t s, int32_t cs, int32_t c2, int32_t wi,
                                   int32_t wc, int32_t kQ, int32_t *j_in, int32_t *j_cr,
                                   int *sat)
{{
    const int64_t din = {out["din"]}; /* rate format */
    const int64_t dcr = {out["dcr"]};
    *j_in = q_sat32(c + q_mul64(din, kQ, SINS_Q_KQ_FRAC + SINS_Q_RATE_FRAC - 30), sat);
    *j_cr = q_sat32(s + q_mul64(dcr, kQ, SINS_Q_KQ_FRAC + SINS_Q_RATE_FRAC - 30), sat);
}}

#endif /* SINS_Q_GYRO_JAC_GEN_H */
"""


def gen_vectors(n: int = 24, seed: int = 20101) -> str:
    rng = random.Random(seed)
    rng_step = random.Random(seed + 1)  # its own stream: the residual's rows stay as they were
    partials = [sp.diff(RESIDUAL, u) for u in UNKNOWNS]
    # the remainder straight from its definition, r(w + d) - r(w) - J d, not its factored form
    step = {w_in: w_in + d_in, w_cr: w_cr + d_cr, wdot: wdot + d_wdot}
    rem_def = (RESIDUAL.subs(step, simultaneous=True) - RESIDUAL
               - sum(dr * du for dr, du in zip(partials, (d_in, d_cr, d_wdot), strict=True)))
    rows = []
    rem_rows = []
    for _ in range(n):
        vals = {
            Q: rng.uniform(3e-5, 7e-5),
            H: rng.uniform(0.1, 0.4),
            C: rng.uniform(1.0, 4.0),
            B: rng.uniform(3e-5, 7e-5),
            b: rng.uniform(5e-3, 3e-2),
            beta: rng.uniform(-1.2, 1.2),
            beta_d: rng.uniform(-5.0, 5.0),
            beta_dd: rng.uniform(-500.0, 500.0),
            w_in: rng.uniform(-15.0, 15.0),
            w_cr: rng.uniform(-15.0, 15.0),
            wdot: rng.uniform(-50.0, 50.0),
        }
        exact = {k: sp.Float(v, 30) for k, v in vals.items()}
        outs = [sp.N(e.subs(exact), 30) for e in [RESIDUAL, *partials]]
        ins = [vals[k] for k in (Q, H, C, B, b, beta, beta_d, beta_dd, w_in, w_cr, wdot)]
        rows.append("    {" + ", ".join(f"{v!r}" for v in ins) + ",\n     "
                    + ", ".join(f"{float(o)!r}" for o in outs) + "},")
        # a step of the size of one sample's rate change, up to a large one
        dv = {d_in: rng_step.uniform(-1.0, 1.0) * 10.0 ** rng_step.uniform(-4, 1),
              d_cr: rng_step.uniform(-1.0, 1.0) * 10.0 ** rng_step.uniform(-4, 1),
              d_wdot: rng_step.uniform(-1.0, 1.0) * 10.0 ** rng_step.uniform(-1, 4)}
        rem = sp.N(rem_def.subs({**exact, **{k: sp.Float(v, 30) for k, v in dv.items()}}), 30)
        rem_rows.append("    {" + ", ".join(f"{v!r}" for v in ins) + ",\n     "
                        + ", ".join(f"{v!r}" for v in dv.values()) + f", {float(rem)!r}}},")
    return f"""/*
 * gyro_model_vectors.h - GENERATED by tools/gen_gyro_model.py: random points of the gyro balance
 * of eq. (1), evaluated by the SymPy derivation at 30 significant digits. Do not edit.
 * Columns: Q H C B b beta beta_d beta_dd w_in w_cr wdot | r dr_dwin dr_dwcr dr_dwdot
 * gyro_remainder_vectors: the same columns as inputs, then a step d_in d_cr d_wdot | the
 * remainder r(w + d) - r(w) - J(w) d by its definition (not the generated factored form).
 */
#ifndef GYRO_MODEL_VECTORS_H
#define GYRO_MODEL_VECTORS_H

static const double gyro_model_vectors[][15] = {{
{chr(10).join(rows)}
}};

static const double gyro_remainder_vectors[][15] = {{
{chr(10).join(rem_rows)}
}};

#endif /* GYRO_MODEL_VECTORS_H */
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="fail if the committed files are stale")
    args = ap.parse_args()
    outputs = {GEN_H: gen_header(), GEN_Q_H: gen_q_header(), VEC_H: gen_vectors()}
    stale = [p for p, text in outputs.items() if not p.exists() or p.read_text() != text]
    if args.check:
        for p in stale:
            print(f"stale generated file: {p.relative_to(ROOT)} (run: make gen)", file=sys.stderr)
        return 1 if stale else 0
    for p, text in outputs.items():
        p.write_text(text)
        print(f"wrote {p.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
