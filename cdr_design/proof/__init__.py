"""Exact proofs of a gains document in rational arithmetic (``cdr-verify --exact``; docs/maths.md, M16).

``rational`` reads every number of the document as the exact decimal it denotes,
``linalg`` decides definiteness and Hurwitz stability exactly, ``observer``,
``feedback`` and ``graph`` prove each claim, ``document`` runs them all.
"""
