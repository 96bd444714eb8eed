"""Certified spectra of large strongly connected components (issue 22; docs/maths.md, M20).

Each claim is checked against an independent computation that could disagree: eigenvalue
balls of python-flint (arb, 128 bits, radii below 1e-20, so a disc that misses a true
eigenvalue by more than that fails), dense eigensolvers, closed forms.
"""

from __future__ import annotations

import json

import flint
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
from typer.testing import CliRunner

from cdr_design.rules import cholesky_above
from cdr_design.synthesis.dense_block import DenseBlock, lyapunov_quasi
from cdr_design.synthesis.enclosure import interval_discs, laplacian_enclosure
from cdr_design.synthesis.graph import laplacian
from cdr_design.synthesis.spectrum import laplacian_bound

pytestmark = pytest.mark.numerics


def _reference(M: np.ndarray) -> tuple[np.ndarray, float]:
    """The eigenvalues of the float matrix M as 128-bit balls: (midpoints, largest radius)."""
    old = flint.ctx.prec
    flint.ctx.prec = 128
    try:
        A = flint.acb_mat([[flint.acb(float(x)) for x in row] for row in M])
        balls = A.eig(multiple=False)
        mids = np.array([complex(float(b.real.mid()), float(b.imag.mid())) for b in balls])
        rad = max(float(b.real.rad()) + float(b.imag.rad()) for b in balls)
    finally:
        flint.ctx.prec = old
    return mids, rad


def _contained(centers, radii, points, slack) -> bool:
    """Every point lies in some disc (up to ``slack``, the reference's own radius)."""
    dist = np.abs(points[:, None] - centers[None, :]) - radii[None, :]
    return bool(np.all(dist.min(axis=1) <= slack))


def _adjacency(edges, n) -> sp.csr_array:
    rows = [i for i, _, _ in edges]
    cols = [j for _, j, _ in edges]
    return sp.csr_array((np.array([w for _, _, w in edges]), (rows, cols)), shape=(n, n))


def _random_digraph(n: int, seed: int) -> sp.csr_array:
    """A directed ring with weights in [0.5, 2] and 2 n random links: strongly connected."""
    rng = np.random.default_rng(seed)
    links = {(i, (i + 1) % n): rng.uniform(0.5, 2.0) for i in range(n)}
    while len(links) < 3 * n:
        a, b = (int(v) for v in rng.choice(n, 2, replace=False))
        links.setdefault((a, b), rng.uniform(0.1, 1.0))
    return laplacian(_adjacency([(a, b, w) for (a, b), w in links.items()], n))


def _nonzero(L: np.ndarray) -> tuple[np.ndarray, float]:
    mids, rad = _reference(L)
    return np.delete(mids, np.argmin(np.abs(mids))), rad


@pytest.mark.parametrize("n, seed", [(90, 0), (120, 1)])
def test_discs_of_random_strongly_connected_digraphs_contain_the_eigenvalues(n, seed):
    lap = _random_digraph(n, seed)
    enc = laplacian_enclosure(lap)
    assert enc.certified and "certified discs from one Schur form" in enc.method
    true, rad = _nonzero(lap.toarray())
    assert rad < 1e-20
    assert _contained(enc.centers, enc.radii, true, rad)
    assert enc.radii.max() < 1e-9  # and useful: well-conditioned eigenvectors
    bound = laplacian_bound(lap)  # the same discs: a bound just below the true least real part
    alpha = float(true.real.min())
    assert bound.certified and alpha * (1 - 1e-8) <= bound.lower <= alpha


def test_discs_of_a_circulant_contain_the_closed_form_and_the_reference():
    n = 100  # links i -> i + 1 (weight 1) and i -> i + 3 (weight 0.5): a normal matrix
    lap = laplacian(_adjacency([(i, (i + 1) % n, 1.0) for i in range(n)]
                               + [(i, (i + 3) % n, 0.5) for i in range(n)], n))
    enc = laplacian_enclosure(lap)
    k = np.arange(1, n)
    closed = 1.5 - np.exp(2j * np.pi * k / n) - 0.5 * np.exp(6j * np.pi * k / n)
    true, rad = _nonzero(lap.toarray())
    assert enc.certified and _contained(enc.centers, enc.radii, true, rad)
    assert _contained(enc.centers, enc.radii, closed, 1e-13)
    assert enc.radii.max() < 1e-11


def _similar(eigen_block: np.ndarray, m: int, seed: int) -> np.ndarray:
    """``X diag(block, random) X^-1`` with a random well-conditioned X: a dense m x m matrix whose
    spectrum contains the block's (a Jordan block, a nearly defective pair)."""
    rng = np.random.default_rng(seed)
    k = eigen_block.shape[0]
    D = np.zeros((m, m))
    D[:k, :k] = eigen_block
    D[k:, k:] = np.diag(rng.uniform(1.0, 5.0, m - k))
    X = np.eye(m) + 0.3 * rng.standard_normal((m, m)) / np.sqrt(m)
    return X @ D @ np.linalg.inv(X)


@pytest.mark.parametrize("what, block", [
    ("a Jordan block of size 2", np.array([[2.0, 1.0], [0.0, 2.0]])),
    ("a Jordan block of size 3", np.array([[2.0, 1.0, 0.0], [0.0, 2.0, 1.0], [0.0, 0.0, 2.0]])),
    ("a nearly defective pair at distance 1e-8", np.array([[2.0, 1.0], [0.0, 2.0 + 1e-8]])),
])
def test_discs_stay_sound_for_defective_and_nearly_defective_blocks(what, block):
    """Computed eigenvalues of a Jordan block of size m miss by about eps^(1/m) (1e-8, 6e-6): a
    sqrt(eps) allowance would not contain them; the certified discs widen to do so."""
    B = _similar(block, 80, seed=3)
    got = DenseBlock(sp.csr_array(B))
    centers, radii, certified, why = got.discs()
    true, rad = _reference(B)
    assert rad < 1e-20
    assert certified, why
    assert _contained(centers, radii, true, rad)
    near = np.abs(true - 2.0) < 1e-3  # the defective ones: their discs are wide, as they must be
    miss = np.abs(got.eigenvalues[:, None] - true[None, near]).min(axis=0)
    assert miss.max() > 1e-10 and radii.max() >= miss.max()
    assert np.median(radii) < 1e-6  # the others keep useful discs


def test_lyapunov_certificate_of_a_non_normal_ring():
    """A directed ring of 300 with weights 0.5-2 (non-normal).  The Lyapunov matrix from the one
    Schur form proves Re(lambda) > a just below alpha and cannot prove it just above (alpha from
    the characteristic polynomial prod(w_i - lambda) = prod(w_i), by Newton in complex128)."""
    n = 300
    rng = np.random.default_rng(7)
    w = rng.uniform(0.5, 2.0, n)
    lap = laplacian(_adjacency([(i, (i + 1) % n, w[i]) for i in range(n)], n))
    # the least roots satisfy sum log(1 - lambda / w_i) = 2 pi i k, k = +-1
    lam = 2j * np.pi / np.sum(-1.0 / w)
    for _ in range(50):
        f = np.sum(np.log1p(-lam / w)) + 2j * np.pi
        lam -= f / np.sum(-1.0 / (w - lam))
    alpha = abs(lam.real)
    nz = np.linalg.eigvals(lap.toarray())
    assert np.sort(nz.real)[1] == pytest.approx(alpha, rel=1e-6)  # the dense solver agrees
    sub = lap[1:, 1:]
    block = DenseBlock(sub, np.ones(n - 1), lap[[0], 1:].toarray().ravel(), np.zeros(n - 1))
    assert block.lyapunov_holds(alpha * (1 - 1e-4))
    assert not block.lyapunov_holds(alpha * (1 + 1e-6))
    bound = laplacian_bound(lap)
    assert bound.certified and alpha * (1 - 1e-4) <= bound.lower <= alpha


def test_lyapunov_quasi_solves_the_triangular_equation():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((300, 300)) - 20 * np.eye(300)
    T, _ = sla.schur(A, output="real")
    C = rng.standard_normal((300, 300))
    C = C + C.T
    X = lyapunov_quasi(T, C)
    assert np.linalg.norm(T.T @ X + X @ T - C) <= 1e-10 * np.linalg.norm(C)
    assert np.allclose(X, X.T, atol=1e-10 * np.abs(X).max())


def test_cholesky_above_against_a_known_spectrum():
    rng = np.random.default_rng(1)
    Q, _ = np.linalg.qr(rng.standard_normal((200, 200)))
    A = (Q * np.linspace(1e-3, 10.0, 200)) @ Q.T
    A = (A + A.T) / 2
    assert cholesky_above(A, 1e-3 * (1 - 1e-4)).holds
    assert not cholesky_above(A, 1e-3 * (1 + 1e-4)).holds
    v = cholesky_above(A, 0.5e-3, perturbation=1e-4)
    assert v.holds and v.bound > 1e-4  # the perturbation is paid for
    assert not cholesky_above(A, 0.5e-3, perturbation=6e-4).holds
    # a NaN pivot passes LAPACK's "<= 0" test, and inf - inf makes one: neither proves anything
    # (the second matrix has lambda_min = -1e308; found by a review of this rule)
    assert not cholesky_above(np.array([[1.0, np.nan], [np.nan, 1.0]]), 0.5).holds
    big = np.array([[.01, .01, .01, 1e308], [.01, 1.01, 1.01, 0], [.01, 1.01, 2.01, 0], [1e308, 0, 0, 1]])
    assert not cholesky_above(big, 0.0).holds


def test_symmetric_source_above_the_dense_limit_is_an_interval():
    """An undirected ring of 1,600 (above DENSE_LIMIT): lambda_2 = 2 - 2 cos(2 pi / n) (double),
    proven by one Cholesky factorisation; the discs cover [floor, Gershgorin ceiling = 4]."""
    n = 1600
    edges = [(i, (i + 1) % n, 1.0) for i in range(n)] + [((i + 1) % n, i, 1.0) for i in range(n)]
    lap = laplacian(_adjacency(edges, n))
    lam2 = 2 - 2 * np.cos(2 * np.pi / n)
    bound = laplacian_bound(lap)
    assert bound.certified and "Cholesky" in bound.method
    assert lam2 * (1 - 1e-2) <= bound.lower <= lam2
    enc = laplacian_enclosure(lap)
    grid = np.linspace(bound.lower, 4.0, 5001)
    assert enc.certified and _contained(enc.centers, enc.radii, grid.astype(complex), 0.0)
    assert enc.least_real_part >= bound.lower * (1 - 1e-12)


def test_interval_discs_cover_the_interval():
    c, r = interval_discs(1e-6, 40.0, 64)
    grid = np.concatenate(([1e-6, 40.0], np.geomspace(1e-6, 40.0, 20001)))
    assert c.size == 64 and _contained(c, r, grid.astype(complex), 0.0)
    assert (c.real - r).min() >= 1e-6 * (1 - 1e-12) and (c.real + r).max() <= 40.0 * (1 + 1e-12)


def test_a_tampered_spectral_claim_on_a_2000_agent_ring_is_refused(tmp_path):
    """The design's stored lower bound is proven again, at its value, by cdr-verify; raised 1 %
    above the true alpha of the 2,000-agent directed ring, it is refused (exit 1)."""
    from cdr_design.cli.verify import app as verify_app
    from cdr_design.pipeline import design
    from cdr_design.spec import parse_spec

    import yaml
    from conftest import CONFIGS

    n = 2000
    doc = yaml.safe_load((CONFIGS / "yf22_leaderless.yaml").read_text())
    doc["graph"] = {"agents": n, "edges": [[i, i % n + 1] for i in range(1, n + 1)]}
    doc["design"] = {"mode": "leaderless", "coupling": "spectral", "c": 1e6}
    d = design(parse_spec(doc), cross_check=False)
    good = tmp_path / "gains.json"
    d.save(good)
    stored = json.loads(good.read_text())
    alpha = 1 - np.cos(2 * np.pi / n)
    lower = stored["certificates"]["coupling"]["claims"]["spectral"]["lower"]
    assert alpha * (1 - 1e-4) <= lower <= alpha  # disc radii of 1e-10 around an alpha of 5e-6
    assert d.certificate.ok  # the design's own re-check proved it at its value
    runner = CliRunner()
    stored["certificates"]["coupling"]["claims"]["spectral"]["lower"] = alpha * 1.01
    stored["certificates"]["coupling"]["claims"]["spectral"]["c_min"] = 1.0 / (alpha * 1.01)
    bad = tmp_path / "tampered.json"
    bad.write_text(json.dumps(stored))
    result = runner.invoke(verify_app, [str(bad), "--certificates-only"])
    assert result.exit_code == 1 and "1 failed" in result.output
    assert "coupling claim spectral: min Re(lambda) >= lower" in result.output


def test_an_undirected_component_without_a_positive_floor_is_not_enclosed(monkeypatch):
    """A path of 80 with one link of 1e-12: lambda_2 is about 1e-14, below the Cholesky proof's own
    rounding allowance, so the proven floor is not positive; the interval enclosure says so (it
    used to build NaN discs).  DENSE_LIMIT lowered to 40 to take the large-component path."""
    from cdr_design.synthesis import enclosure

    monkeypatch.setattr(enclosure, "DENSE_LIMIT", 40)
    n = 80
    w = np.ones(n - 1)
    w[40] = 1e-12
    edges = [(i, i + 1, w[i]) for i in range(n - 1)] + [(i + 1, i, w[i]) for i in range(n - 1)]
    enc = laplacian_enclosure(laplacian(_adjacency(edges, n)))
    assert not enc.certified and "lambda_2 has no certified positive floor" in enc.why
    with pytest.raises(ValueError):
        interval_discs(0.0, 1.0)
