"""Reading a problem: strict YAML (``yamlio``), field primitives (``fields``), the
parser (``parser``), the memory estimate it checks before allocating (``limits``) and
the frozen data model with its normalisation (``model``)."""

from cdr_design.spec.model import (CChoice, Coupling, DesignSpec, Graph, KChoice, Mode, ObserverRoute, Recipe, SimulationSpec, Spec, System,
                                   spec_sha256)
from cdr_design.spec.parser import load_spec, parse_spec, replace_spec
from cdr_design.spec.matrices import from_matrices

# ``Spec.from_matrices`` lives in spec/matrices.py (it needs the parser, which needs the
# model: defined on the class there would be an import cycle); every import of the model
# runs this package first, so the class always has it.
Spec.from_matrices = staticmethod(from_matrices)
# ``Spec.replace`` likewise lives in spec/parser.py (it reads the changed document again).
Spec.replace = replace_spec

__all__ = ["Mode", "Recipe", "KChoice", "Coupling", "CChoice", "ObserverRoute", "System", "Graph", "DesignSpec", "SimulationSpec", "Spec",
           "parse_spec", "load_spec", "replace_spec", "spec_sha256", "from_matrices"]
