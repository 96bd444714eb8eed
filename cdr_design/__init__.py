"""cdr_design: certified consensus disturbance observers after Ding (IEEE TIE, 2015).

The pipeline, one module a step: ``yamlio`` / ``spec`` (read and validate the
problem) -> ``graph`` (sparse Laplacian, spanning trees, connectivity) ->
``assumptions`` -> ``observer`` (LMI (4)) -> ``lemma3`` / ``feedback`` ->
``design`` (the whole design) -> ``certificate`` (re-check, no cvxpy) ->
``report`` / ``simulate`` / ``plots`` -> ``cli``.
"""

__version__ = "0.1.0"
