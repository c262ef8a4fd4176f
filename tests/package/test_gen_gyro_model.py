"""tools/gen_gyro_model.py's remainder of eq. (1): the residual is exactly quadratic in the rates,
so r(w + d) = r(w) + J(w) d + R(d) with R independent of w (the gyro solve's chord iterations
rely on it), checked at random rational points without the factored form; and the generator
refuses a residual whose remainder is not of that form (it would emit a wrong R silently)."""

from __future__ import annotations

import random
import sys
from pathlib import Path

import pytest
import sympy as sp

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))

import gen_gyro_model as g


def test_remainder_is_exact_at_random_points() -> None:
    k2, k11 = g.remainder_coefficients()
    partials = [sp.diff(g.RESIDUAL, u) for u in g.UNKNOWNS]
    rng = random.Random(5)
    for _ in range(20):
        v = {x: sp.Rational(rng.randint(-900, 900), rng.randint(1, 97)) for x in
             (g.Q, g.H, g.C, g.B, g.b, g.beta, g.beta_d, g.beta_dd, g.w_in, g.w_cr, g.wdot,
              g.d_in, g.d_cr, g.d_wdot)}
        step = {g.w_in: v[g.w_in] + v[g.d_in], g.w_cr: v[g.w_cr] + v[g.d_cr],
                g.wdot: v[g.wdot] + v[g.d_wdot]}
        at = {k: x for k, x in v.items() if k not in (g.d_in, g.d_cr, g.d_wdot)}
        r0 = g.RESIDUAL.subs(at)
        r1 = g.RESIDUAL.subs({**at, **step})
        lin = sum(d.subs(at) * v[du] for d, du in zip(partials, (g.d_in, g.d_cr, g.d_wdot),
                                                      strict=True))
        trig = {g.s: sp.sin(v[g.beta]), g.c: sp.cos(v[g.beta]), g.c2: sp.cos(2 * v[g.beta])}
        rem = (k2.subs(at).subs(trig) * (v[g.d_in] ** 2 - v[g.d_cr] ** 2)
               + k11.subs(at).subs(trig) * v[g.d_in] * v[g.d_cr])
        assert abs(sp.N(r1 - r0 - lin - rem, 40)) < sp.Float("1e-30")


def test_a_residual_not_quadratic_is_refused() -> None:
    with pytest.raises(ValueError, match="step alone"):  # a cubic rate term: R depends on w
        g.remainder_coefficients(g.RESIDUAL + g.Q * g.w_in**3)
    with pytest.raises(ValueError, match="step alone"):  # wdot^2: R depends on d_wdot
        g.remainder_coefficients(g.RESIDUAL + g.B * g.wdot**2)
    with pytest.raises(ValueError, match="d_in\\^2 - d_cr\\^2"):  # squares not of opposite sign
        g.remainder_coefficients(g.RESIDUAL + g.Q * g.w_cr**2)


def test_generated_header_carries_the_remainder() -> None:
    text = g.gen_header()
    assert "sins_gyro_remainder_coef" in text and "sins_gyro_remainder(" in text
    assert g.GEN_H.read_text() == text  # the committed header is the generator's (make gen)
