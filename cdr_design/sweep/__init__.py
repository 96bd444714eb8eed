"""``cdr-sweep``: design studies over many networks, parameters and link failures, on Dask.

``graphs`` (the graph families and link failures, seeded), ``study`` (the study file),
``points`` (the study expanded into keyed points with their resolved specs), ``columns``
(the results table: one home for its columns and outcomes), ``worker`` (one point, run
in-process on a Dask worker), ``store`` (the results folder: points.csv appended
atomically, study.json, parquet), ``engine`` (the Dask cluster and the loop),
``plots`` and ``summary`` (what a finished study shows).
"""
