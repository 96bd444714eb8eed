"""The coupling gain c and the three routes that certify it (docs/maths.md, M12).

Each route rests on the identity ``Q G = H'`` (M4):

``lemma3``
    Leader-follower: Lemma 3's P and r0, ``c >= 2 p_max / r0`` (Theorem 6).
    Leaderless: ``c alpha >= 1`` with alpha the least real part of the nonzero
    eigenvalues of L (Theorem 4).
``spectral``
    ``c min Re(lambda) >= 1`` over the eigenvalues of Lbar (or the nonzero ones of L),
    with min Re(lambda) bounded from below by a certificate per strongly connected
    component (:mod:`cdr_design.synthesis.spectrum`, M6).
``exact``
    No bound on c: the chosen c itself, with every block ``A_H - c lambda G H`` proven
    to have abscissa ``<= -rate < 0`` for every lambda in certified enclosures of the
    spectrum (:mod:`cdr_design.synthesis.enclosure`, :mod:`cdr_design.synthesis.exact`).

``auto`` evaluates every route the graph allows, claims each that certifies c and
names the least conservative (exact, then spectral, then lemma3); with ``design.c``
omitted, the one whose c_min set c (:func:`auto_route`).  The certified
error rate of a lemma3 or spectral claim is the LMI's (``ObserverDesign.rate``,
independent of c); that of an exact claim is its own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdr_design.synthesis.coupling import bound_verdict, c_rtol, default_c
from cdr_design.synthesis.enclosure import Enclosure, follower_enclosure, laplacian_enclosure
from cdr_design.synthesis.exact import RateCertificate, certified_rate
from cdr_design.synthesis.fastest import GridThreshold, fastest_c, grid_threshold
from cdr_design.synthesis.spectrum import SpectralBound, follower_bound, laplacian_bound
from cdr_design.errors import DesignError
from cdr_design.rules import digits, exact_rate_stored, spectral_lower_stored
from cdr_design.spec import Coupling, Mode

__all__ = ["ROUTES", "RouteEvidence", "CouplingResult", "certify_coupling", "spectral_evidence",
           "least_conservative", "auto_route", "FastestSearch"]

#: The routes, least conservative first: the order ``auto`` prefers them in.
ROUTES = (Coupling.EXACT, Coupling.SPECTRAL, Coupling.LEMMA3)


def least_conservative(routes) -> Coupling:
    """The first of ``routes`` in :data:`ROUTES` order."""
    routes = set(routes)
    return next(r for r in ROUTES if r in routes)


def auto_route(claims, c_omitted: bool) -> Coupling:
    """The route ``auto`` names among its claims: the least conservative one; but when
    ``design.c`` is omitted, c is 1.1 x the least certified c_min, and the route is the
    one whose c_min that is (the least conservative bound route claimed: spectral's is
    never above lemma3's, M5), so that "c = 1.1 x the chosen route's c_min" holds."""
    claims = set(claims)
    bounds = claims & {Coupling.SPECTRAL, Coupling.LEMMA3}
    return least_conservative(bounds if c_omitted and bounds else claims)


@dataclass(frozen=True)
class RouteEvidence:
    """One route evaluated at the chosen c.

    Attributes
    ----------
    route : Coupling
    available : bool
        Whether the route could be evaluated on this graph at all.
    c_min : float or None
        The certified lower bound on c (lemma3, spectral); None for exact, which has none.
    holds : bool
        The route certifies c.
    rate : float or None
        The certified exponent of the error dynamics when it holds.
    detail : str
        What the route showed, or why it does not hold or is not available.
    """

    route: Coupling
    available: bool
    c_min: float | None
    holds: bool
    rate: float | None
    detail: str


@dataclass(frozen=True)
class FastestSearch:
    """``design.c: fastest``: the bounded search over c and what it found (numeric)."""

    lo: float
    hi: float
    c: float
    estimate: float


@dataclass(frozen=True)
class CouplingResult:
    """The chosen c, the route that certifies it and every route's evidence."""

    c: float
    route: Coupling
    requested: Coupling
    evidence: tuple[RouteEvidence, ...]
    spectral: SpectralBound | None
    spectral_lower: float | None
    enclosure: Enclosure | None
    exact: RateCertificate | None
    grid: GridThreshold | None
    fastest: FastestSearch | None

    def of(self, route: Coupling) -> RouteEvidence:
        return next(e for e in self.evidence if e.route is route)

    @property
    def claims(self) -> tuple[Coupling, ...]:
        """The routes the document claims: every one that holds (``auto``), else the requested one."""
        if self.requested is Coupling.AUTO:
            return tuple(e.route for e in self.evidence if e.holds)
        return (self.requested,)

    @property
    def error_rate(self) -> float:
        """The best certified error-dynamics exponent among the claims."""
        return max(self.of(r).rate for r in self.claims)

    @property
    def c_min(self) -> float | None:
        """The chosen route's certified c_min; None for the exact route, which certifies c by a
        rate at c and has no certified minimum (see :attr:`grid_threshold`)."""
        return self.of(self.route).c_min

    @property
    def grid_threshold(self) -> float | None:
        """The least c of the exact route's log grid above which every grid point has Hurwitz
        error dynamics: a grid result, not a certificate (None when the grid was not run)."""
        return self.grid.threshold if self.grid is not None else None


def spectral_evidence(mode: Mode, matrix, at: float | None = None) -> tuple[SpectralBound, float | None]:
    """The certified bound on min Re(lambda), and the lower bound a document stores
    (``rules.spectral_lower_stored``: a little below it, so that a re-check on another
    machine, which re-derives the bound, still finds it at least as large).  ``at``: a
    stored bound to prove rather than search (leaderless source components)."""
    bound = follower_bound(matrix) if mode is Mode.LEADER_FOLLOWER else laplacian_bound(matrix, at)
    if not bound.certified or not 0 < bound.lower < np.inf:
        return bound, None
    return bound, spectral_lower_stored(bound.lower)


def _refusal(c: float, evidence: list[RouteEvidence], requested: Coupling) -> DesignError:
    shown = [e for e in evidence if requested is Coupling.AUTO or e.route is requested]
    which = "any route" if requested is Coupling.AUTO else f"the {requested.value} route"
    if len(shown) == 1:
        return DesignError("design.c", f"the coupling gain {shown[0].detail}.")
    parts = "; ".join(f"{e.route.value}: {e.detail}" for e in shown)
    return DesignError("design.c", f"the coupling gain c = {digits(c)} is not certified by {which}: {parts}.")


def _row_names(spec) -> tuple[str, ...]:
    """The agent of each row of the matrix the routes judge: L's rows are the agents, Lbar's the followers."""
    agents = spec.graph.agents
    if spec.design.mode is Mode.LEADER_FOLLOWER:
        return tuple(a for i, a in enumerate(agents) if i != spec.design.leader)
    return tuple(agents)


def _grid_refusal(spec, grid: GridThreshold) -> str:
    """Why the grid has no threshold: not Hurwitz at its top, or rounding cannot decide there
    (then with the span of the edge weights, which is what puts the blocks' norms out of reach)."""
    if not grid.why:
        return f"the error dynamics are not Hurwitz even at the top of the grid ({grid.label})"
    if "rounding cannot decide" not in grid.why:
        return grid.why
    weights = np.abs(np.asarray(spec.graph.weights, dtype=float))
    weights = weights[weights > 0]
    span = (f" because the edge weights span {weights.min():.3g} to {weights.max():.3g} (a ratio of "
            f"{weights.max() / weights.min():.3g})" if weights.size else "")
    return f"{grid.why}{span}"


def certify_coupling(spec, A_H: np.ndarray, H: np.ndarray, G: np.ndarray, lmi_rate: float,
                     matrix, lemma3_c_min: float | None, lemma3_what: str,
                     c_floor: float | None = None) -> CouplingResult:
    """Choose c and certify it by every route the graph allows (module docstring).

    Parameters
    ----------
    matrix : sparse
        Lbar (leader-follower) or L (leaderless).
    lmi_rate : float
        The observer's certified exponent when ``c Re(lambda) >= 1`` (lemma3, spectral).
    lemma3_c_min : float or None
        ``2 p_max / r0`` (leader-follower) or ``1 / alpha`` (leaderless); None when not available.
    lemma3_what : str
        How lemma3's c_min reads in messages (``"2 p_max / r0"``, ``"1 / alpha"``).
    c_floor : float or None
        ``design.string_gain`` or ``design.settle``: the least c found that meets it; an
        omitted c is raised to it (a c the user gives is never changed).

    Raises
    ------
    DesignError
        ``design.c``: no route (or not the requested one) certifies c; ``design.coupling``:
        the requested route is not available on this graph, or ``fastest`` cannot search.
    """
    d = spec.design
    mode, requested = d.mode, d.coupling
    bound, lower = spectral_evidence(mode, matrix)
    sp_c_min = 1.0 / lower if lower is not None else None
    enc = follower_enclosure(matrix) if mode is Mode.LEADER_FOLLOWER else laplacian_enclosure(matrix)
    enc_ok = enc.certified

    certified_mins = [m for m in (sp_c_min, lemma3_c_min) if m is not None]
    spectral_failure = bound.failure(_row_names(spec))
    if requested is Coupling.SPECTRAL and sp_c_min is None:
        others = ("coupling exact or lemma3, or auto (which tries every route), or mode leader-follower"
                  if mode is Mode.LEADERLESS else "coupling exact or lemma3, or auto (which tries every route)")
        raise DesignError("design.coupling", f"the spectral route is not available on this graph: "
                                             f"{spectral_failure}; use {others}.")
    if requested is Coupling.EXACT and not enc_ok:
        raise DesignError("design.coupling", f"the exact route is not available on this graph: {enc.why}; "
                                             "use coupling auto, spectral or lemma3.")
    c_ref = min(certified_mins) if certified_mins else None
    grid = None
    if enc_ok and c_ref is not None:
        grid = grid_threshold(A_H, G, H, enc.centers, c_ref)

    fastest = None
    if d.fastest:
        if grid is not None and not np.isfinite(grid.threshold):
            raise DesignError("design.c", f"'fastest' has nothing to search: {_grid_refusal(spec, grid)}; "
                                          "give c as a number.")
        if not enc_ok or grid is None:
            raise DesignError("design.c", f"'fastest' needs the exact route's certified spectrum, which is "
                                          f"not available on this graph: {enc.why or 'no certified bound on c to scale the search'}; "
                                          "give c as a number.")
        c, estimate = fastest_c(A_H, G, H, enc.centers, grid.threshold, grid.top)
        fastest = FastestSearch(grid.threshold, grid.top, c, estimate)
    elif d.c_value is not None:
        c = d.c_value
    elif requested is Coupling.LEMMA3:
        if lemma3_c_min is None:
            raise DesignError("design.coupling", "the lemma3 route is not available on this graph.")
        c = default_c(lemma3_c_min)
    elif requested is Coupling.SPECTRAL:
        c = default_c(sp_c_min)
    elif requested is Coupling.EXACT:
        if grid is not None and not np.isfinite(grid.threshold):
            raise DesignError("design.c", f"the exact route finds no c on its grid with Hurwitz error dynamics: "
                                          f"{_grid_refusal(spec, grid)}; give c as a number.")
        if grid is None:
            raise DesignError("design.coupling", "the exact route has no grid threshold to scale c from on "
                                                 "this graph (no certified bound on c); give c as a number.")
        c = default_c(grid.threshold)
    else:
        if c_ref is None:
            raise DesignError("design.c", f"no route certifies a c_min on this graph ({spectral_failure}); "
                                          "give c as a number to try the exact route.")
        c = default_c(c_ref)

    if c_floor is not None and d.c_value is None and not d.fastest:
        c = max(c, float(c_floor))
    evidence: list[RouteEvidence] = []
    exact = None
    if enc_ok:
        exact = certified_rate(A_H, G, H, c, enc)
        if exact.certified:  # store a little less, proven again at exactly that rate
            stored = certified_rate(A_H, G, H, c, enc, target=exact_rate_stored(exact.rate))
            exact = stored if stored.certified else exact
        detail = (f"every block A_H - c lambda G H has abscissa <= -{exact.rate:.6g} over {exact.discs} "
                  f"certified eigenvalue {'disc' if exact.discs == 1 else 'discs'} ({enc.method})" if exact.certified else
                  f"not certified at c = {digits(c)}: {exact.why or f'numeric abscissa {exact.abscissa:.6g}'}")
        evidence.append(RouteEvidence(Coupling.EXACT, True, None, exact.certified,
                                      exact.rate if exact.certified else None, detail))
    else:
        evidence.append(RouteEvidence(Coupling.EXACT, False, None, False, None, f"not available: {enc.why}"))
    for route, c_min, what, why_not in (
            (Coupling.SPECTRAL, sp_c_min, "1 / min Re(lambda)", spectral_failure),
            (Coupling.LEMMA3, lemma3_c_min, lemma3_what, "not available on this graph")):
        if c_min is None:
            evidence.append(RouteEvidence(route, False, None, False, None, f"not available: {why_not}"))
            continue
        holds, detail = bound_verdict(c, c_min, c_rtol(mode, route), what)
        evidence.append(RouteEvidence(route, True, c_min, holds, lmi_rate if holds else None, detail))

    holding = [e.route for e in evidence if e.holds]
    if requested is Coupling.AUTO:
        if not holding:
            raise _refusal(c, evidence, requested)
        route = auto_route(holding, c_omitted=d.c is None)
    else:
        if requested not in holding:
            raise _refusal(c, evidence, requested)
        route = requested
    return CouplingResult(c=float(c), route=route, requested=requested, evidence=tuple(evidence),
                          spectral=bound, spectral_lower=lower, enclosure=enc if enc_ok else None,
                          exact=exact, grid=grid, fastest=fastest)
