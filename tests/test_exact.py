"""cdr_design.synthesis.exact: certified decay rates over eigenvalue enclosures, the grid
threshold and the fastest c, on the paper's example and on synthetic cases with known answers.

Tolerances: the certified rate may sit below the numeric one by the search's goal loss
(1e-4 relative) and never above it; numeric rates of the paper's example are compared
with the issue's three-digit numbers to 2e-3 (the SDP's Q, hence G, is only defined to
the solver's tolerance, which moves them by far less).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from cdr_design.synthesis.coupling import error_abscissa
from cdr_design.synthesis.enclosure import Enclosure, follower_enclosure, laplacian_enclosure
from cdr_design.synthesis.exact import RATE_GOAL_LOSS, certified_rate, rate_estimate
from cdr_design.synthesis.fastest import fastest_c, grid_threshold
from cdr_design.synthesis.graph import follower_block, laplacian
from cdr_design.synthesis.observer import augmented
from cdr_design.synthesis.observer_sdp import lmi_observer
from cdr_design.rules import robust_lyapunov
from cdr_design.spec import load_spec
from conftest import CONFIGS
from test_enclosure import _formation_lbar

pytestmark = pytest.mark.numerics


@pytest.fixture(scope="module")
def paper():
    """(A_H, G, H, Lbar) of configs/yf22.yaml, G from the LMI (4) as the design computes it."""
    spec = load_spec(CONFIGS / "yf22.yaml")
    A_H, H = augmented(spec.system.A, spec.system.D, spec.system.S)
    G = lmi_observer(A_H, H).G
    lbar = follower_block(laplacian(spec.graph.adjacency()), spec.design.leader)[0]
    return A_H, G, H, lbar


@pytest.fixture(scope="module")
def paper_enc(paper):
    return follower_enclosure(paper[3])


def test_robust_lyapunov_flips_at_its_bound():
    # X = I, M = -I: S = 2 I exactly, so the rule holds iff 2 > 2 ||X|| p + rounding
    eye = np.eye(3)
    assert robust_lyapunov(eye, -eye, 0.99).holds
    assert not robust_lyapunov(eye, -eye, 1.0).holds
    assert not robust_lyapunov(-eye, -eye, 0.0).holds  # X not positive definite
    assert not robust_lyapunov(eye, [-eye, eye], 0.0).holds  # one M of two fails


def test_certified_rate_at_c10_matches_the_numeric_rate(paper, paper_enc):
    A_H, G, H, lbar = paper
    rc = certified_rate(A_H, G, H, 10.0, paper_enc)
    numeric = -rc.abscissa
    assert rc.certified and rc.why == ""
    assert numeric == pytest.approx(0.476, abs=2e-3)  # the number
    # the same abscissa as the design's own error_abscissa on the dense eigenvalues
    assert numeric == pytest.approx(-error_abscissa(A_H, G, H, 10.0, np.linalg.eigvals(lbar.toarray())),
                                    rel=1e-9)
    assert numeric * (1 - 2 * RATE_GOAL_LOSS) <= rc.rate <= numeric
    # reflected conjugate pair: 4 eigenvalues, 3 regions
    assert rc.discs == 3


def test_a_stored_rate_rechecks_and_one_above_the_true_rate_fails(paper, paper_enc):
    A_H, G, H, _ = paper
    rc = certified_rate(A_H, G, H, 10.0, paper_enc)
    again = certified_rate(A_H, G, H, 10.0, paper_enc, target=rc.rate)
    assert again.certified and again.rate == rc.rate
    above = certified_rate(A_H, G, H, 10.0, paper_enc, target=-rc.abscissa * 1.01)
    assert not above.certified and above.rate == -np.inf
    assert "is not certified on the disc" in above.why


@pytest.mark.parametrize("c", [-1.0, 0.0])
def test_a_c_with_a_block_not_hurwitz_is_not_certified(paper, paper_enc, c):
    A_H, G, H, _ = paper
    rc = certified_rate(A_H, G, H, c, paper_enc)
    assert rc.abscissa >= 0  # c = 0 leaves A_H's axis eigenvalues; c < 0 destabilises
    assert not rc.certified and not rc.rate > 0 and "not Hurwitz" in rc.why


def test_a_disc_that_reaches_an_unstable_lambda_does_not_certify(paper):
    A_H, G, H, _ = paper
    z = 0.18082749  # the paper's least eigenvalue of Lbar, rounded
    assert rate_estimate(A_H, G, H, 10.0, [z - 0.2]) < 0  # lambda = -0.019: unstable block
    alone = certified_rate(A_H, G, H, 10.0, Enclosure([z], [0.0], "one point", 1, 1, True))
    assert alone.certified and alone.rate > 1.5  # the centre itself decays fast
    wide = certified_rate(A_H, G, H, 10.0, Enclosure([z], [0.2], "wide disc", 1, 1, True))
    # refused before any search: the disc's leftmost point has a block that is not Hurwitz
    assert not wide.certified and "reaches a point where the error dynamics are not Hurwitz" in wide.why
    assert wide.discs == 0 and "|mu - (0.180827+0j)| <= 0.2" in wide.why
    assert not certified_rate(A_H, G, H, 10.0, Enclosure([z], [0.2], "wide", 1, 1, True), target=0.1).certified


def test_an_uncertified_enclosure_certifies_nothing(paper):
    A_H, G, H, _ = paper
    rc = certified_rate(A_H, G, H, 10.0, Enclosure((), (), "none", 2, 2000, False, "too big"))
    assert not rc.certified and rc.rate == -np.inf and "too big" in rc.why


def test_leaderless_complex_eigenvalues():
    spec = load_spec(CONFIGS / "yf22_leaderless.yaml")
    A_H, H = augmented(spec.system.A, spec.system.D, spec.system.S)
    G = lmi_observer(A_H, H).G
    enc = laplacian_enclosure(laplacian(spec.graph.adjacency()))
    exact = np.array([1 + 1j, 1 - 1j, 2.0, 2.0])  # the nonzero eigenvalues of L, exactly
    for c in (0.1, 1.1, 10.0):
        rc = certified_rate(A_H, G, H, c, enc)
        numeric = -error_abscissa(A_H, G, H, c, exact)
        assert rc.certified
        assert numeric * (1 - 2 * RATE_GOAL_LOSS) - 1e-9 <= rc.rate <= numeric + 1e-9


def test_grid_threshold_on_the_paper_example(paper, paper_enc):
    A_H, G, H, _ = paper
    gt = grid_threshold(A_H, G, H, paper_enc.centers, 1.0)
    # the issue: Hurwitz for every c from 1e-4 to 100
    assert gt.lo == 1e-4 and gt.hi == 100.0 and gt.threshold == gt.lo
    assert all(gt.hurwitz) and gt.label.startswith("<= 0.0001") and gt.points == 25
    assert max(gt.abscissae) < 0


def test_grid_threshold_with_a_known_answer():
    # x' = x - c x: Hurwitz iff c > 1; on the grid 10^(k/4), the first point above 1 is 10^(1/4)
    one = np.array([[1.0]])
    gt = grid_threshold(one, one, one, [1.0], 1.0)
    assert gt.threshold == pytest.approx(10 ** 0.25, rel=1e-12)
    assert gt.label.startswith("in (1, 1.78]")
    assert not gt.hurwitz[16] and gt.c_values[16] == pytest.approx(1.0)  # c = 1: abscissa 0
    never = grid_threshold(one, -one, one, [1.0], 1.0)
    assert never.threshold == np.inf and never.label.startswith("> 100")


def test_fastest_c_on_the_paper_example(paper, paper_enc):
    A_H, G, H, _ = paper
    centers = paper_enc.centers
    assert rate_estimate(A_H, G, H, 5.0, centers) == pytest.approx(0.526, abs=2e-3)  # the issue
    c_best, best = fastest_c(A_H, G, H, centers, 1e-4, 100.0)
    assert best == pytest.approx(rate_estimate(A_H, G, H, c_best, centers), rel=1e-12)
    spectral = 1.0 / min(paper_enc.centers.real)
    assert spectral == pytest.approx(5.53, abs=5e-3)
    assert best >= rate_estimate(A_H, G, H, 1.1 * spectral, centers)
    # nothing on a fine independent grid beats it
    scan = [rate_estimate(A_H, G, H, c, centers) for c in np.geomspace(1e-4, 100.0, 400)]
    assert best >= max(scan) - 1e-9
    # the "peaks near c = 5" is a coarse-grid reading: the peak is lower and higher
    assert 2.0 < c_best < 4.0 and best > 0.526 + 0.05
    # and the exact route certifies the fastest c
    rc = certified_rate(A_H, G, H, c_best, paper_enc)
    assert rc.certified and rc.rate >= best * (1 - 2 * RATE_GOAL_LOSS)


def test_formation_of_100000_followers(paper):
    A_H, G, H, _ = paper
    enc = follower_enclosure(_formation_lbar(100_000))
    assert enc.certified and enc.centers.real.min() == 1.0
    rc = certified_rate(A_H, G, H, 10.0, enc)
    assert rc.certified and rc.discs == 3
    numeric = rate_estimate(A_H, G, H, 10.0, [1.0, 2.0, 3.0])
    assert numeric * (1 - 2 * RATE_GOAL_LOSS) <= rc.rate <= numeric


def test_many_distinct_discs_are_certified_by_refinement(paper):
    # 20,000 distinct real eigenvalues (random weights: every in-degree distinct), far more
    # than one Lyapunov test each would allow cheaply
    A_H, G, H, _ = paper
    rng = np.random.default_rng(5)
    n = 20_000
    lbar = sp.diags_array(rng.uniform(0.5, 6.0, n)).tocsr()
    lbar = sp.csr_array(lbar + sp.diags_array(-rng.uniform(0.1, 0.4, n - 1), offsets=-1))
    enc = follower_enclosure(lbar)
    assert enc.certified and enc.discs == n
    rc = certified_rate(A_H, G, H, 10.0, enc)
    numeric = -rc.abscissa
    assert rc.certified and rc.discs < n
    assert numeric * (1 - 2 * RATE_GOAL_LOSS) <= rc.rate <= numeric


# --------------------------------------------- the grid on weights spanning ten decades


def abscissa60(A_H, G, H, c: float, lam) -> float:
    """max Re eig(A_H - c lambda G H) in 60-digit ball arithmetic (python-flint), independent of
    numpy/LAPACK: the floats are read exactly, c lambda G H is formed without rounding, and the
    eigenvalues come with certified radii.  Returns the upper end of the largest real part's ball."""
    from flint import acb, acb_mat, ctx

    old = ctx.dps
    ctx.dps = 60
    try:
        GH = np.asarray(G) @ np.asarray(H)  # exact here: H = [I, 0]
        assert np.array_equal(GH[:, :np.asarray(G).shape[1]], G)
        k = acb(float(c)) * acb(complex(lam).real, complex(lam).imag)
        M = acb_mat([[acb(float(A_H[i, j])) - k * acb(float(GH[i, j])) for j in range(A_H.shape[1])]
                     for i in range(A_H.shape[0])])
        worst = max((e.real for e in M.eig(multiple=True)), key=lambda r: float(r.mid()))
        return float(worst.mid()) + float(worst.rad())
    finally:
        ctx.dps = old


#: The eigenvalues of Lbar for tests/data/wide_weights_1e5.yaml: Lbar is triangular and each
#: follower has one in-edge, so they are the weights themselves, exactly.
WIDE_1E5 = np.array([1e5, 1e-5, 1.0])


def test_the_grid_judges_each_block_on_its_own_scale(paper):
    """Weights 1e5 and 1e-5: at the top of the grid (c = 1e7) the block of |lambda| = 1e5 has norm
    1e12 ||G H|| and its rounding bound (2.4) exceeds its true abscissa (-0.4335): the whole-network
    rule called that 'not Hurwitz' and 'fastest' refused.  Per block, the smaller blocks are decided
    and the largest is proven Hurwitz by a Lyapunov matrix, so the grid is Hurwitz everywhere."""
    A_H, G, H, _ = paper
    gt = grid_threshold(A_H, G, H, WIDE_1E5, 1e5)
    assert (gt.lo, gt.hi, gt.points) == (pytest.approx(10.0), pytest.approx(1e7), 25)
    truth = [max(abscissa60(A_H, G, H, c, lam) for lam in WIDE_1E5) for c in gt.c_values]
    assert max(truth) < 0  # the truth: Hurwitz at every grid point
    # the block of |lambda| = 1e5 at c = 1e7 (its limit depends on G, the SDP's, to its tolerance: 1e-4)
    assert truth[-1] == pytest.approx(-0.43349, abs=1e-4)
    assert gt.threshold == gt.lo and all(gt.hurwitz)
    from cdr_design.rules import abscissa_rounding, block_abscissa_rounding

    assert abscissa_rounding(A_H, G, H, gt.hi, WIDE_1E5) > 2.0  # the old rule cannot decide the top
    assert block_abscissa_rounding(A_H, G, H, gt.hi, [1e-5])[0] < 1e-9  # the smallest block can be
    assert gt.threshold == gt.lo and all(gt.hurwitz) and gt.why == ""
    # the top three points are proven (bound 0.75 to 2.4 against -0.4335); the search stops below them
    assert gt.verdicts[-3:] == ("proven",) * 3 and set(gt.verdicts[:-3]) == {"hurwitz"}
    assert gt.top == gt.c_values[-4] == pytest.approx(10 ** 6.25)
    assert "3 of them proven by a Lyapunov matrix" in gt.label


def test_the_grid_says_when_rounding_cannot_decide(paper):
    """Weights 1e9 and 1e-9: every block of |lambda| = 1e9 has norm above 1e15 on the grid; its
    rounding bound (236 at the bottom) dwarfs its abscissa and no Lyapunov matrix survives the
    rounding of forming it.  The truth (60 digits) is Hurwitz everywhere; the grid says undecided."""
    A_H, G, H, _ = paper
    lam = np.array([1e9, 1e-9, 1.0])
    gt = grid_threshold(A_H, G, H, lam, 1e9)
    assert abscissa60(A_H, G, H, gt.lo, 1e9) == pytest.approx(-0.43349, abs=1e-4)
    assert abscissa60(A_H, G, H, gt.hi, 1e9) == pytest.approx(-0.43349, abs=1e-4)
    assert max(abscissa60(A_H, G, H, c, z) for c in (gt.lo, gt.hi) for z in lam) < 0
    assert gt.threshold == np.inf and not any(gt.hurwitz)
    assert gt.label.startswith("undecided") and "not Hurwitz" not in gt.label + gt.why
    assert set(gt.verdicts) == {"undecided"} and gt.top == np.inf
    from cdr_design.rules import block_abscissa_rounding

    bound = block_abscissa_rounding(A_H, G, H, gt.lo, [1e9])[0]
    assert 200 < bound < 300
    assert f"at c = {gt.lo:.3g} the block of |lambda| = 1e+09 has computed abscissa" in gt.why
    assert f"inside its rounding bound {bound:.3g}" in gt.why and "no Lyapunov matrix proves it" in gt.why
    assert "rounding cannot decide whether the error dynamics are Hurwitz at 25 of the 25 grid points" in gt.why


def test_batched_rectangle_tests_agree_with_one_at_a_time(paper):
    """The batched test (Kronecker X per rectangle, corners on stacks) must give the verdict of
    the one-rectangle test on every rectangle: real and complex, thin and wide, at rates that
    pass and that fail."""
    from cdr_design.synthesis import exact as ex

    A_H, G, H, _ = paper
    p = ex._problem(A_H, G, H)
    rng = np.random.default_rng(5)
    boxes = []
    for _ in range(60):
        re, im = rng.uniform(0.05, 3.0), rng.choice([0.0, rng.uniform(0.0, 1.5)])
        w, h = rng.choice([0.0, 1e-6, 1e-2, 0.3]), rng.choice([0.0, 1e-6, 0.2])
        boxes.append(ex._Box(re, re + w, im, im + h))
    for beta in (0.05, 0.3, 1.0):
        many = ex._certifies_many(p, 10.0, boxes, beta)
        one = np.array([ex._certifies(p, 10.0, box, beta) for box in boxes])
        assert np.array_equal(many, one)
    assert ex._certifies_many(p, 10.0, boxes, 0.05).any() and not ex._certifies_many(p, 10.0, boxes, 1.0).all()
