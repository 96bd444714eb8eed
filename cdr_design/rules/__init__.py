"""Every tolerance and acceptance rule that the design, the certificate check and the
simulation share: one home, so that they cannot disagree.

Each rule is a small function whose docstring states the bound, what it is relative
to and why that is sound; ``docs/maths.md`` (M10) gives the longer argument.  A rule
returns the number it judged and the bound it applied (a :class:`Verdict`), so that
callers can print the digits that decide.  The README's "What the checks demand" lists
these rules one to one.

One module per subject, every name re-exported here (``from cdr_design.rules import X``):

* :mod:`~cdr_design.rules.core`: machine precision, :class:`Verdict`, the rounding of
  symmetric and nonsymmetric eigenvalues and of singular values, definiteness, Hurwitz;
* :mod:`~cdr_design.rules.observer`: Assumption 1, observability, the stored Q and G,
  the LQR gain, the decay-rate and gain-bound objectives;
* :mod:`~cdr_design.rules.graph`: undirected edges, recomputed eigenvalues of L,
  Lemma 3's Gershgorin certificate and recipes;
* :mod:`~cdr_design.rules.coupling_gain`: c against c_min, stored rates and bounds,
  ``c: fastest``, the exact route's proof steps;
* :mod:`~cdr_design.rules.simulation`: the simulation verdicts, the stiff propagator and the
  spectral route;
* :mod:`~cdr_design.rules.spectra`: the size limits of certified spectra and the Cholesky
  definiteness proof;
* :mod:`~cdr_design.rules.transient`: the proof steps of the transient bound and the string
  gains.
"""

from __future__ import annotations

from cdr_design.rules import core as _core, coupling_gain as _coupling_gain, graph as _graph
from cdr_design.rules import observer as _observer, simulation as _simulation, spectra as _spectra
from cdr_design.rules import transient as _transient
from cdr_design.rules.core import *  # noqa: F401,F403
from cdr_design.rules.coupling_gain import *  # noqa: F401,F403
from cdr_design.rules.graph import *  # noqa: F401,F403
from cdr_design.rules.observer import *  # noqa: F401,F403
from cdr_design.rules.simulation import *  # noqa: F401,F403
from cdr_design.rules.spectra import *  # noqa: F401,F403
from cdr_design.rules.transient import *  # noqa: F401,F403

__all__ = [*_core.__all__, *_observer.__all__, *_graph.__all__, *_coupling_gain.__all__, *_simulation.__all__, *_spectra.__all__,
           *_transient.__all__]
