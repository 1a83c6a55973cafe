"""Reading a saved model's files, and checking that they agree — before anything acts.

A model is ``NAME.zip`` (Stable-Baselines3) with, when written by :func:`agents.save`,
``NAME.policy.json`` (the algorithm and the env options it was trained with) and
``NAME.normalization.npz`` (its observation statistics). A plain SB3 zip (trained elsewhere,
e.g. with rl_zoo3 on ``formation_env/Follower-v0``) has no sidecar: its algorithm is read from
the zip itself, its env options are given by the caller, and its observation statistics come
from a ``vecnormalize.pkl`` beside it when there is one. Every unreadable or inconsistent file
is one :class:`ModelFileError` that names the file.
"""

from __future__ import annotations

import json
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from agents.policy import Normalization

PLAIN_OPTIONS = ("action_type", "slip_signals", "true_mu", "estimated_mu", "mu_estimate")
"""The env options a plain SB3 zip may be given (it has no sidecar that records them);
``mu_estimate`` is the old name of ``true_mu``."""


class ModelFileError(ValueError):
    """A saved model's file that is missing, unreadable or inconsistent with the others."""

    def __init__(self, path: Path, problem: str) -> None:
        self.path = Path(path)
        super().__init__(f"{path}: {problem}")


def sidecars(path: Path) -> tuple[Path, Path]:
    """``NAME.policy.json`` and ``NAME.normalization.npz`` beside ``NAME.zip``."""
    stem = path.with_suffix("")
    return stem.with_suffix(".policy.json"), stem.with_suffix(".normalization.npz")


def algorithm_in_zip(path: Path) -> str:
    """ "ppo", "sac" or "td3": the algorithm whose policy the SB3 zip ``path`` holds."""
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, OSError) as error:
        raise ModelFileError(
            path, f"not a readable Stable-Baselines3 model ({type(error).__name__}: {error})"
        ) from None
    module = str(data.get("policy_class", {}).get("__module__", ""))
    if module.endswith("sac.policies"):
        return "sac"
    if module.endswith("td3.policies"):
        return "td3"
    if module.endswith("common.policies") and "clip_range" in data:
        return "ppo"
    raise ModelFileError(
        path, f"holds a policy of {module or 'an unknown module'}; supported: PPO, SAC, TD3"
    )


def read_metadata(info: Path) -> dict[str, Any]:
    """The ``.policy.json`` sidecar as a dict (with its required keys)."""
    try:
        metadata = json.loads(info.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ModelFileError(info, f"is not valid JSON ({error})") from None
    if not isinstance(metadata, dict):
        raise ModelFileError(info, f"holds {type(metadata).__name__}, not a JSON object")
    missing = [key for key in ("algo", "action_type") if key not in metadata]
    if missing:
        raise ModelFileError(info, f"lacks the key(s) {missing} (written by agents.save)")
    return metadata


def plain_metadata(algo: str, options: dict[str, Any] | None) -> dict[str, Any]:
    """Metadata for a plain SB3 zip: its algorithm and the env options the caller states
    (default: torque actions, no optional observation blocks — Follower-v0's defaults on the
    dynamic plants)."""
    options = dict(options or {})
    unknown = sorted(set(options) - set(PLAIN_OPTIONS))
    if unknown:
        raise ValueError(f"agents.load: unknown option(s) {unknown}; valid: {list(PLAIN_OPTIONS)}")
    return {
        "algo": algo,
        "action_type": options.get("action_type", "torque"),
        "slip_signals": bool(options.get("slip_signals", False)),
        "true_mu": bool(options.get("true_mu", options.get("mu_estimate", False))),
        "estimated_mu": bool(options.get("estimated_mu", False)),
        "residual": None,
        "residual_scale": 1.0,
        "source": "plain Stable-Baselines3 zip",
    }


def find_vecnormalize(path: Path) -> Path | None:
    """The ``vecnormalize.pkl`` of a plain SB3 zip: beside it (``VecNormalize.save`` next to
    ``model.save``), or in a folder below its own (rl_zoo3 writes ``RUN/ENV.zip`` and
    ``RUN/best_model.zip`` with ``RUN/ENV/vecnormalize.pkl``, ENV possibly nested such as
    ``formation_env/Follower-v0``). None, with a warning, when there is none; a
    ``ModelFileError`` when several could be meant."""
    import warnings

    folder = path.parent
    found = [folder / "vecnormalize.pkl"] if (folder / "vecnormalize.pkl").is_file() else []
    if not found:
        found = sorted({*folder.glob("*/vecnormalize.pkl"), *folder.glob("*/*/vecnormalize.pkl")})
    if len(found) > 1:
        raise ModelFileError(
            path, f"several vecnormalize.pkl could belong to it ({[str(f) for f in found]}); "
            "pass normalization=",
        )  # fmt: skip
    if not found:
        warnings.warn(
            f"{path}: no vecnormalize.pkl found beside it or below its folder; loading it "
            "without observation statistics (pass normalization= if it was trained with "
            "VecNormalize)",
            stacklevel=3,
        )
        return None
    return found[0]


def read_normalization(path: Path) -> Normalization | None:
    """Observation statistics from our ``.npz`` or from SB3's pickled ``VecNormalize``
    (``vecnormalize.pkl``; None when it did not normalise observations)."""
    try:
        if path.suffix == ".npz":
            return Normalization.load(path)
        with open(path, "rb") as stream:
            saved = pickle.load(stream)  # SB3's own format; only load files you trust
    except Exception as error:  # noqa: BLE001 (any unreadable statistics file)
        raise ModelFileError(
            path, f"is not readable observation statistics ({type(error).__name__}: {error})"
        ) from None
    rms = getattr(saved, "obs_rms", None)
    if rms is None or not hasattr(rms, "mean"):
        raise ModelFileError(path, "is not a pickled VecNormalize with observation statistics")
    if not getattr(saved, "norm_obs", True):
        return None
    return Normalization(
        np.asarray(rms.mean), np.asarray(rms.var), float(saved.clip_obs), float(saved.epsilon)
    )


def check_normalization(path: Path, normalization: Normalization, size: int) -> None:
    """The statistics must be finite, of the model's observation size, with var ≥ 0."""
    mean, var = np.asarray(normalization.mean), np.asarray(normalization.var)
    if mean.shape != (size,) or var.shape != (size,):
        raise ModelFileError(
            path, f"holds statistics of shape {mean.shape}/{var.shape}; the model takes "
            f"observations of {size} entries",
        )  # fmt: skip
    if not (np.isfinite(mean).all() and np.isfinite(var).all() and (var >= 0).all()):
        raise ModelFileError(path, "holds non-finite or negative observation statistics")
