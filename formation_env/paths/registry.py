"""Build paths by name: ``make("l_shape")``, ``make({"name": "circle", "radius": 5})``."""

from __future__ import annotations

import inspect
import json
from collections import OrderedDict
from typing import Any

from .base import Path
from .circle import CirclePath
from .figure_eight import FigureEightPath
from .lines import LShapePath, StraightPath
from .sinusoid import SinusoidPath
from .spline import RandomSplinePath

PATHS: dict[str, type[Path]] = {
    cls.name: cls
    for cls in (
        LShapePath,
        SinusoidPath,
        StraightPath,
        CirclePath,
        FigureEightPath,
        RandomSplinePath,
    )
}
"""Registry: path name -> class."""


def available() -> dict[str, str]:
    """Path name -> one-line description."""
    return {name: cls.description for name, cls in PATHS.items()}


def parameters(name: str) -> dict[str, Any]:
    """Constructor keyword -> default value for the path ``name``."""
    signature = inspect.signature(_class(name).__init__)
    return {key: p.default for key, p in signature.parameters.items() if key != "self"}


def _class(name: Any) -> type[Path]:
    if not isinstance(name, str) or name not in PATHS:
        raise ValueError(f"unknown path name {name!r}; valid names: {sorted(PATHS)}")
    return PATHS[name]


BUILT_PATHS = 64
"""How many built paths :func:`make` keeps, least recently used first out."""
_built: OrderedDict[str, Path] = OrderedDict()


def make(spec: str | dict[str, Any] | Path) -> Path:
    """A path from its name, a ``{"name": ..., **kwargs}`` mapping, or a ``Path`` (returned).

    Unknown names and unknown keywords raise ``ValueError`` listing the valid ones; bad values
    raise ``ValueError`` naming the field, the value and the allowed range.

    Paths are immutable, so equal specs share one built path (the last :data:`BUILT_PATHS`
    specs): its lazily built closest-point search index is built once per process, not once
    per pool (an evaluation builds a pool per policy, and its leader law another).
    """
    if isinstance(spec, Path):
        return spec
    try:
        key = json.dumps(spec, sort_keys=True, allow_nan=True)
    except (TypeError, ValueError):  # values json cannot spell (arrays): built, not shared
        return _build(spec)
    path = _built.get(key)
    if path is None:
        path = _built[key] = _build(spec)
        if len(_built) > BUILT_PATHS:
            _built.popitem(last=False)
    else:
        _built.move_to_end(key)
    return path


def _build(spec: Any) -> Path:
    if isinstance(spec, str):
        return _class(spec)()
    if not isinstance(spec, dict):
        raise ValueError(f"a path spec must be a name or a dict with a 'name', got {spec!r}")
    kwargs = dict(spec)
    if "name" not in kwargs:
        raise ValueError(f"a path spec dict needs a 'name'; valid names: {sorted(PATHS)}")
    name = kwargs.pop("name")
    cls = _class(name)
    valid = parameters(name)
    unknown = sorted(set(kwargs) - set(valid))
    if unknown:
        raise ValueError(
            f"unknown keyword(s) {unknown} for path {name!r}; valid keywords: {sorted(valid)}"
        )
    return cls(**kwargs)
