"""Each parsed edge's weight as the spec writes it, for a reader that needs the number
exactly as written (the exact proofs, :mod:`cdr_design.proof.rational`).

The structure of the graph -- the agents, which edges exist, their order, the weight of
an edge written without one -- is the parser's (:func:`cdr_design.spec.parser.parse_spec`),
taken from the :class:`~cdr_design.spec.model.Graph` it built; the section is read only
for the place where each of those edges' weight is written.
"""

from __future__ import annotations

from itertools import repeat
from typing import Any

from cdr_design.spec.model import Graph

__all__ = ["written_weights"]


def written_weights(section: dict, graph: Graph) -> list[Any]:
    """The weight of every edge of ``graph``, in its (receiver, sender) order, as written.

    Parameters
    ----------
    section : dict
        The ``graph`` section ``graph`` was parsed from, its numbers read by any reader
        (floats, or exact rationals): an ``adjacency``, edges ``[from, to]`` /
        ``[from, to, weight]``, or the parallel lists ``from``, ``to``, ``weight``.
    graph : Graph
        The parser's graph of that section.

    Returns
    -------
    list
        One value per edge of ``graph``: the section's number for it, or the parsed
        weight (a float) where the section writes no weight (the parser's default).

    Raises
    ------
    AssertionError
        The section is not the one ``graph`` was parsed from (a bug of the caller).
    """
    receivers, senders = graph.receivers.tolist(), graph.senders.tolist()
    adjacency = section.get("adjacency")
    if adjacency is not None:  # a_ij > 0: agent i receives agent j
        return [adjacency[i][j] for i, j in zip(receivers, senders)]
    edges = section["edges"]
    if isinstance(edges, dict):  # the compact form; no weight list: every edge unweighted
        weights = edges.get("weight")
        rows = zip(edges["from"], edges["to"], repeat(None) if weights is None else weights)
    else:
        rows = ((edge[0], edge[1], edge[2] if len(edge) == 3 else None) for edge in edges)
    at = {(graph.index_of(to), graph.index_of(sender)): w for sender, to, w in rows}
    assert len(at) == graph.E, f"the section writes {len(at)} edges, the parsed graph has {graph.E}"
    parsed = graph.weights.tolist()
    return [parsed[k] if at[edge] is None else at[edge] for k, edge in enumerate(zip(receivers, senders))]
