"""Interoperation with other Python control libraries (optional extras): ``control``
(python-control) StateSpace models in and out."""
