"""Leader reference paths (docs/paths.md), vectorised over any leading dimensions.

>>> from formation_env.paths import make
>>> path = make("l_shape")
>>> q = path.query([[5.0, 1.0], [11.0, 3.0]])
>>> q.lateral, q.segment
(array([ 1., -1.]), array([0, 1]))

Every path answers ``query(points, segment=None) -> PathQuery``, ``advance(points, segment)``
(the segment-switching rule), ``reference(t) -> Reference``, ``sample(num)`` and ``to_dict()``.
Definitions, sign conventions and accuracy: docs/paths.md.
"""

from .base import Path, PathQuery, Reference, wrap_angle
from .circle import CirclePath
from .figure_eight import FigureEightPath
from .lines import LShapePath, PolylinePath, StraightPath
from .parametric import ParametricPath
from .pool import PathPool
from .registry import PATHS, available, make, parameters
from .sinusoid import SinusoidPath
from .spline import RandomSplinePath

__all__ = [
    "PATHS",
    "CirclePath",
    "FigureEightPath",
    "LShapePath",
    "ParametricPath",
    "Path",
    "PathPool",
    "PathQuery",
    "PolylinePath",
    "RandomSplinePath",
    "Reference",
    "SinusoidPath",
    "StraightPath",
    "available",
    "make",
    "parameters",
    "wrap_angle",
]
