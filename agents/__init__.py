"""Learned follower policies behind the baselines' Policy protocol.

>>> import agents
>>> policy = agents.load("runs/ppo/best_model.zip")          # doctest: +SKIP
>>> policy = agents.resolve("lpsi_io")                       # a baseline, by name

A saved model ``NAME.zip`` (Stable-Baselines3) travels with two sidecar files written by
:func:`save`: ``NAME.policy.json`` (the algorithm and the environment options it was trained
with) and ``NAME.normalization.npz`` (its ``VecNormalize`` observation statistics, if any).
:func:`load` also takes a plain SB3 zip trained elsewhere (see :mod:`agents.model_files`), and
checks every file against the others before it returns. A follower exported from Ray RLlib
(``NAME.npz``, a plain MLP: :mod:`agents.exported`) loads the same way, as does a run folder
that holds one as ``policy.npz`` (``formation train --backend rllib`` writes it).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from agents import model_files
from agents.model_files import ModelFileError, sidecars
from agents.policy import LearnedPolicy, Normalization
from baselines.base import Policy

ALGORITHMS = ("ppo", "sac", "td3")
EXPORTED_NAME = "policy.npz"
"""The exported follower a run folder holds (``formation train --backend rllib``)."""


def algorithm_class(name: str) -> Any:
    """The SB3 class of ``name`` (ppo, sac, td3)."""
    import stable_baselines3 as sb3

    classes = {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}
    if name not in classes:
        raise ValueError(f"unknown algorithm {name!r}; valid: {list(ALGORITHMS)}")
    return classes[name]


def save(
    model: Any,
    path: str | Path,
    metadata: dict[str, Any],
    normalization: Normalization | None = None,
) -> Path:
    """Write ``path`` (.zip) and its sidecars; returns the .zip path."""
    path = Path(path).with_suffix(".zip")
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    info, stats = sidecars(path)
    metadata = {**metadata, "normalize_observations": normalization is not None}
    info.write_text(json.dumps(metadata, indent=2))
    if normalization is not None:
        normalization.save(stats)
    elif stats.exists():
        stats.unlink()
    return path


def load(
    path: str | Path,
    deterministic: bool = True,
    *,
    options: dict[str, Any] | None = None,
    normalization: str | Path | None = None,
) -> LearnedPolicy:
    """A :class:`LearnedPolicy` from a saved model (CPU), its files checked first: the zip is
    a readable SB3 model whose algorithm is the sidecar's, the observation statistics are
    present when the sidecar says the model was trained with them and match its observation
    size, and the observation the policy builds is the one the model takes. Any disagreement
    is a :class:`ModelFileError` naming the file.

    A plain SB3 zip (no ``.policy.json``) is loaded too: ``options`` states the env options it
    was trained with (``action_type``, ``slip_signals``, ``true_mu``; default torque, no
    optional blocks), ``normalization`` a ``vecnormalize.pkl`` or ``.npz`` of its observation
    statistics (default: :func:`agents.model_files.find_vecnormalize` — beside the zip or in
    the folders rl_zoo3 writes it to; a warning says when none is found)."""
    path = saved_model_file(path)
    if path.suffix == ".npz":
        return _load_exported(path, deterministic, options, normalization)
    info, stats = sidecars(path)
    algo = model_files.algorithm_in_zip(path)
    if info.exists():
        if options is not None:
            raise ValueError(f"agents.load: {info.name} records the env options; drop options=")
        metadata = model_files.read_metadata(info)
        if metadata["algo"] != algo:
            raise ModelFileError(info, f"says algo {metadata['algo']!r}; {path.name} holds {algo}")
    else:
        metadata = model_files.plain_metadata(algo, options)
        if normalization is None:
            normalization = model_files.find_vecnormalize(path)
    stats = Path(normalization) if normalization is not None else stats
    if not stats.exists() and (normalization is not None or metadata.get("normalize_observations")):
        raise ModelFileError(
            stats, "is missing: the model was trained on normalised observations, and without "
            "their statistics it would act on wrongly scaled inputs",
        )  # fmt: skip
    statistics = model_files.read_normalization(stats) if stats.exists() else None
    algorithm = algorithm_class(algo)
    try:
        model = algorithm.load(path, device="cpu")
    except ImportError:
        raise  # a missing or broken library, not the file
    except Exception as error:  # noqa: BLE001 (SB3 raises many kinds on a damaged zip)
        raise ModelFileError(
            path, f"could not be loaded as a {algo} model ({type(error).__name__}: {error})"
        ) from None
    if statistics is not None:
        model_files.check_normalization(stats, statistics, int(model.observation_space.shape[0]))
    try:
        return LearnedPolicy(model, metadata, statistics, deterministic)
    except ValueError as error:
        hint = "" if info.exists() else "; pass the env options it was trained with as options="
        raise ModelFileError(path, f"{error}{hint}") from None


def _load_exported(
    path: Path, deterministic: bool, options: dict[str, Any] | None, normalization: Any
) -> LearnedPolicy:
    """An exported MLP (``NAME.npz`` + ``NAME.policy.json``; :mod:`agents.exported`)."""
    from agents.exported import EXPORTED_ALGORITHMS, MLPModel

    if options is not None or normalization is not None:
        raise ValueError(
            f"agents.load: {path.name} records its options; drop options=/normalization="
        )
    if not path.exists():
        raise FileNotFoundError(f"no exported model at {path}")
    info, stats = sidecars(path)
    if not info.exists():
        raise ModelFileError(info, f"is missing: an exported {path.name} needs its sidecar")
    metadata = model_files.read_metadata(info)
    if metadata["algo"] not in EXPORTED_ALGORITHMS:
        raise ModelFileError(
            info, f"says algo {metadata['algo']!r}; an exported MLP is one of {EXPORTED_ALGORITHMS}"
        )
    model = MLPModel.load(path)
    if metadata.get("normalize_observations") and not stats.exists():
        raise ModelFileError(
            stats, f"is missing: {info.name} says {path.name} was trained on normalised "
            "observations, and without their statistics it would act on wrongly scaled inputs",
        )  # fmt: skip
    statistics = model_files.read_normalization(stats) if stats.exists() else None
    if statistics is not None:
        model_files.check_normalization(stats, statistics, int(model.observation_space.shape[0]))
    extra = ()
    if metadata.get("neighbours"):  # an ES follower that observes its neighbours (train/es.py)
        from formation_env.neighbours import neighbours

        extra = (neighbours(int(metadata["neighbours"]), compiled=False),)
    try:
        return LearnedPolicy(model, metadata, statistics, deterministic, extra)
    except ValueError as error:
        raise ModelFileError(path, str(error)) from None


def saved_model_file(path: str | Path) -> Path:
    """The file :func:`load` reads for ``path``: a folder's exported policy, a .npz, else the
    .zip (the suffix added); ``FileNotFoundError`` when there is none."""
    path = Path(path)
    if path.is_dir() and (path / EXPORTED_NAME).is_file():
        return path / EXPORTED_NAME
    if path.suffix != ".npz" and path.suffix != ".zip":
        path = path.with_suffix(".zip")
    if not path.exists():
        kind = "exported" if path.suffix == ".npz" else "saved"
        raise FileNotFoundError(f"no {kind} model at {path}")
    return path


def is_model_path(name: str) -> bool:
    """Whether :func:`resolve` reads ``name`` as a saved model's path (ends in .zip or .npz,
    or has a folder in it) rather than a baseline's name."""
    return name.endswith((".zip", ".npz")) or "/" in name or "\\" in name


def resolve(name: str) -> Policy:
    """A follower policy by baseline name, or a saved model by its path (ends in .zip or
    .npz, or names a folder)."""
    if is_model_path(name):
        return load(name)
    import baselines

    return baselines.make(name)


__all__ = [
    "ALGORITHMS",
    "LearnedPolicy",
    "ModelFileError",
    "Normalization",
    "algorithm_class",
    "is_model_path",
    "load",
    "resolve",
    "saved_model_file",
    "save",
]
