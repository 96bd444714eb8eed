"""Which route finds the observer's Q (``design.observer: lmi | riccati | auto``), and the
design by that route with auto's fallback (``docs/maths.md``, M2-M3, M15).

Both routes end in the same certificate (:func:`cdr_design.synthesis.observer.certify`):
Q > 0, (4) at beta and the unit observer re-checked beyond rounding, the rate stored
with two rounding bounds; cdr-verify and ``--exact`` judge the stored Q the same way
whichever route produced it.  The choice is about cost and about what each route can
promise, never about what is certified.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdr_design.synthesis.observer import ObserverDesign
from cdr_design.synthesis.observer_sdp import lmi_observer
from cdr_design.synthesis.riccati import riccati_design
from cdr_design.errors import DesignError, SpecError
from cdr_design.spec import ObserverRoute

__all__ = ["AUTO_LMI_MAX_ORDER", "RouteChoice", "ObserverResult", "choose_observer_route", "design_observer"]

#: ``auto`` solves the LMI up to this order k = n + s (without a gain bound) and uses the
#: Riccati route above it.  Measured on this 2-core machine (one BLAS thread; seeded plants,
#: bench/observer.py): the margin SDP costs 0.35-0.8 s at k = 24 (Clarabel), 0.4 s at
#: k = 48 and 7 s at k = 96 (SCS; Clarabel 6.4 s and over 150 s), the Riccati route
#: 3 ms, 9 ms and 57 ms.  Up to 24 the SDP is cheap beside the rest of the design and
#: certifies about five times the Riccati Q's rate (0.111 against 0.022 at k = 24, with
#: cond(Q) 4.5 against 18), so it is worth its cost; the paper's example (k = 6) and
#: every shipped config are far below, so their numbers are the LMI's as before.
AUTO_LMI_MAX_ORDER = 24


@dataclass(frozen=True)
class RouteChoice:
    """The route chosen and why.

    Attributes
    ----------
    requested : ObserverRoute
        ``design.observer`` as given (``AUTO`` by default).
    route : ObserverRoute
        ``LMI`` or ``RICCATI``: the route tried first.
    reason : str
        One clause for the report (``"k = 96 > 24 and no gain bound"``).
    """

    requested: ObserverRoute
    route: ObserverRoute
    reason: str


def choose_observer_route(requested: ObserverRoute, order: int, gain_bound: float | None) -> RouteChoice:
    """The route for ``design.observer = requested`` at order ``k = n + s``.

    ``lmi`` and ``riccati`` are taken as asked (``riccati`` with a gain bound is refused:
    the bound ``||G||_2 <= g`` is certified through the SDP's constraint ``Q >= I / g'``,
    docs/maths.md, M15, which a Riccati solution does not impose).  ``auto``:

    1. a gain bound (with or without a decay rate) -> the LMI: only its constraint
       certifies the bound;
    2. ``k <= AUTO_LMI_MAX_ORDER`` -> the LMI: cheap there, and it maximises the margin
       (a larger certified rate and a better-conditioned Q than the Riccati route);
    3. otherwise (a margin or a decay rate only, k large) -> Riccati: M3 guarantees (4)
       at beta for the Riccati solution on ``A_H + beta I``, so a decay-rate target is met
       by construction, at O(k^3) instead of the SDP's cost.
    """
    requested = ObserverRoute(requested)
    if requested is ObserverRoute.RICCATI and gain_bound is not None:
        raise SpecError("design.observer", "'riccati' cannot honour design.gain_bound (docs/maths.md, M15); "
                                           "use lmi or auto")
    if requested is not ObserverRoute.AUTO:
        return RouteChoice(requested, requested, f"design.observer {requested.value}")
    if gain_bound is not None:
        return RouteChoice(requested, ObserverRoute.LMI, "a gain bound needs the SDP's Q >= I / g")
    if order <= AUTO_LMI_MAX_ORDER:
        return RouteChoice(requested, ObserverRoute.LMI, f"k = n + s = {order} <= {AUTO_LMI_MAX_ORDER}")
    return RouteChoice(requested, ObserverRoute.RICCATI,
                       f"k = n + s = {order} > {AUTO_LMI_MAX_ORDER} and no gain bound")


@dataclass(frozen=True)
class ObserverResult:
    """The certified observer, the choice that led to it, and auto's fallback (if any).

    ``fallback`` is None, or why the Riccati Q was not used (its re-check failed) when
    auto then solved the LMI; ``route`` is the route that produced ``observer``.
    """

    observer: ObserverDesign
    choice: RouteChoice
    fallback: str | None = None

    @property
    def route(self) -> ObserverRoute:
        return ObserverRoute(self.observer.method)


def design_observer(A_H: np.ndarray, H: np.ndarray, requested: ObserverRoute = ObserverRoute.AUTO, *,
                    decay_rate: float = 0.0, gain_bound: float | None = None) -> ObserverResult:
    """The observer by the route :func:`choose_observer_route` picks.

    Raises
    ------
    DesignError
        The LMI route's errors (:func:`lmi_observer`); ``design.observer: riccati`` whose Q
        does not re-check (field ``design.observer``, with what failed).  ``auto`` whose
        Riccati Q does not re-check solves the LMI instead and says so in ``fallback``.
    """
    choice = choose_observer_route(requested, A_H.shape[0], gain_bound)
    if choice.route is ObserverRoute.LMI:
        return ObserverResult(lmi_observer(A_H, H, decay_rate=decay_rate, gain_bound=gain_bound), choice)
    try:
        return ObserverResult(riccati_design(A_H, H, decay_rate=decay_rate), choice)
    except DesignError as exc:
        if choice.requested is ObserverRoute.RICCATI:
            raise DesignError("design.observer",
                              f"design.observer riccati: the Riccati route's Q did not certify: {exc.message} "
                              "Use design.observer lmi or auto (auto then solves the LMI).") from None
        why = exc.message
    fallback = f"the Riccati route's Q did not certify ({why}); auto solved the LMI instead"
    return ObserverResult(lmi_observer(A_H, H, decay_rate=decay_rate, gain_bound=gain_bound), choice, fallback)
