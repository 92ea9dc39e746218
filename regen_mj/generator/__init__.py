"""Tubular quasi-Halbach linear generator of the ELEMRD (paper section 3): geometry, an
axisymmetric magnetostatic FEM (scikit-fem + gmsh, imported only when a field is solved), the
analytic ring-current check, the winding calibration and the design study.
"""

from .geometry import GeneratorGeometry, initial_geometry, load_geometry, prototype_geometry
from .materials import Materials

__all__ = ["GeneratorGeometry", "Materials", "initial_geometry", "load_geometry", "prototype_geometry"]
