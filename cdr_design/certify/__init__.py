"""Judging a gains document without a solver: the checks and the verifier that reads a file."""
