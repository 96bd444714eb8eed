"""Scale dependence: scaling cannot change observability or stability, so it must not
change a verdict that rests on them; where the numbers really become ill-conditioned,
the refusal must say so and name the scale, never "not observable".
"""

from __future__ import annotations


import numpy as np
import pytest
import yaml

from cdr_design.certify.checks import check_document
from cdr_design.synthesis.assumptions import assumption2, lemma1
from cdr_design.synthesis.coupling import error_abscissa
from cdr_design.synthesis.feedback import choose_feedback
from cdr_design.synthesis.observer import augmented
from cdr_design.errors import DesignError
from cdr_design.pipeline import design
from cdr_design.rules import abscissa_rounding, hurwitz
from cdr_design.spec import parse_spec
from conftest import CONFIGS

pytestmark = pytest.mark.numerics


def scaled(name: str, **factors) -> dict:
    doc = yaml.safe_load((CONFIGS / f"{name}.yaml").read_text())
    for key, f in factors.items():
        doc["system"][key] = (f * np.array(doc["system"][key], dtype=float)).tolist()
    return doc


def test_a_times_1000_designs_and_its_document_verifies():
    """Refused before (exit 1) because the Riccati cross-check failed: now a warning."""
    spec = parse_spec(scaled("yf22", A=1e3))
    result = design(spec)
    report = check_document(result.document(), spec)
    assert report.ok, [c.detail for c in report.failed]
    assert result.c == 10.0 and result.lemma3.c_min == pytest.approx(9.3130, abs=5e-5)  # graph only
    assert result.observer.unit_abscissa < 0
    # the cross-check may warn, but never vetoes; if it warns, it says so
    warned = [n for n in result.notes if "Riccati cross-check" in n]
    assert result.riccati is not None or warned


@pytest.mark.parametrize("factors, scale", [({"A": 1e4}, r"\|\|A\|\|_2 = 4\.33e\+05"),
                                            ({"B": 1e8}, r"\|\|D\|\|_2 = 4\.4e\+09")])
@pytest.mark.parametrize("name", ["yf22", "yf22_adaptive"])
def test_extreme_scales_pass_observability_and_are_refused_as_ill_conditioned(name, factors, scale):
    spec = parse_spec(scaled(name, **factors))
    sysm = spec.system
    A_H, H = augmented(sysm.A, sysm.D, sysm.S)
    # observability is a property of (S, D) (Lemma 1) and cannot change with scaling
    assert assumption2(sysm.S, sysm.D).holds
    assert lemma1(A_H, H).holds
    with pytest.raises(DesignError) as err:
        design(spec)
    message = str(err.value)
    assert "ill-conditioned" in message and "not observable" not in message
    import re

    assert re.search(scale, message), message


def test_a_and_b_times_1000_design_like_the_original(config_designs):
    """A, B x 1e3 (K = 0 stays K = 0): the same graph certificate, a verified document."""
    base = config_designs["yf22"]
    spec = parse_spec(scaled("yf22", A=1e3, B=1e3))
    result = design(spec)
    assert check_document(result.document(), spec).ok
    assert result.route is base.route and result.grid_threshold == pytest.approx(base.grid_threshold, rel=1e-12)
    assert result.feedback.abscissa == pytest.approx(1e3 * base.feedback.abscissa, rel=1e-9)


@pytest.mark.parametrize("scale", [1e-3, 1e3, 1e6])
def test_hurwitz_verdict_of_a_minus_bk_does_not_flip_when_a_and_b_scale(scale):
    rng = np.random.default_rng(5)
    A = rng.standard_normal((4, 4)) + 0.8 * np.eye(4)  # unstable
    B = rng.standard_normal((4, 2))
    K = choose_feedback(A, B, "lqr").K
    base = hurwitz(A - B @ K)
    assert base.holds and np.linalg.eigvals(A).real.max() > 0
    scaled_fb = choose_feedback(scale * A, scale * B, K)  # K given: A - BK scales exactly
    assert scaled_fb.abscissa == pytest.approx(scale * base.value, rel=1e-9)
    # a K that does not stabilise is refused at every scale
    with pytest.raises(DesignError, match="design.K"):
        choose_feedback(scale * A, scale * B, np.zeros((2, 4)))


@pytest.mark.parametrize("config", ["yf22", "yf22_leaderless"])
@pytest.mark.parametrize("scale", [1e-3, 1e3])
def test_error_dynamics_verdict_does_not_flip_under_time_scaling(config_designs, config, scale):
    """A_H -> k A_H, G -> k G (the same design in another unit of time): the abscissa and
    its rounding bound both scale by k (for norms above 1), so the verdict is the same."""
    d = config_designs[config]
    sysm = d.spec.system
    A_H, H = augmented(sysm.A, sysm.D, sysm.S)
    G, lam = d.observer.G, d.spectrum.eigenvalues
    a1 = error_abscissa(A_H, G, H, d.c, lam)
    b1 = abscissa_rounding(A_H, G, H, d.c, lam)
    a2 = error_abscissa(scale * A_H, scale * G, H, d.c, lam)
    b2 = abscissa_rounding(scale * A_H, scale * G, H, d.c, lam)
    assert a2 == pytest.approx(scale * a1, rel=1e-8)
    assert (a1 < -b1) and (a2 < -b2)
    if scale > 1:
        assert b2 == pytest.approx(scale * b1, rel=1e-12)
