"""Shipped models: PPO policies trained here, loadable without training, verified before loading.

``agents.load_pretrained(name)`` returns the Stable-Baselines3 model on the CPU, ready to be the
nominal policy of :class:`wrappers.SupervisorWrapper` (or to act alone). Each model has a card
beside it (``<name>.json``): the command and seed that reproduce it, every hyperparameter, the
library versions, the training time measured here, its held-out evaluation at training time,
and the SHA-256 of its ``.zip``.

**Loading a model runs code.** An SB3 ``.zip`` holds pickled Python objects, and unpickling one
can execute anything its author wrote into it (a crafted zip can call ``os.system`` on load). So
:func:`load_pretrained` checks the file's SHA-256 against its card *before* unpickling, and
refuses a file that differs (changed, truncated, or replaced since it was trained); and
:func:`load_model`, which loads any path, refuses unless called with ``trusted=True``: load only
files whose origin you trust as you would trust code.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported by the loaders alone: listing or describing models stays light
    from stable_baselines3.common.base_class import BaseAlgorithm

__all__ = ["MODELS", "MODELS_DIR", "file_sha256", "load_model", "load_pretrained", "model_card"]

MODELS_DIR = Path(__file__).resolve().parent / "models"

MODELS: dict[str, str] = {
    "ppo-paper-bare": "PPO on the bare paper scenario (violations penalised in the reward only)",
    "ppo-paper-supervised": "PPO under the supervisor on the paper scenario (override penalty 0.5)",
    "ppo-paper-lagrangian": "PPO-Lagrangian on the bare paper scenario (cost limit 0.05)",
    "ppo-clutter-bare": "PPO on the bare clutter scenario",
    "ppo-clutter-supervised": "PPO under the supervisor on the clutter scenario (override penalty 0.5)",
    "ppo-clutter-lagrangian": "PPO-Lagrangian on the bare clutter scenario (cost limit 0.05)",
}


def file_sha256(path: Path | str) -> str:
    """The SHA-256 of the file at ``path``, as hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _path(name: str) -> Path:
    if name not in MODELS:
        raise ValueError(f"Unknown pretrained model {name!r}; known models: {', '.join(MODELS)}")
    path = MODELS_DIR / f"{name}.zip"
    if not path.is_file():
        raise FileNotFoundError(f"The model file of {name!r} is missing: {path}")
    return path


def _algorithm(algo: str) -> type[BaseAlgorithm]:
    from stable_baselines3 import PPO, SAC

    classes: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "ppo-lagrangian": PPO, "sac": SAC}
    if algo not in classes:
        raise ValueError(f"Expected `algo` in {sorted(classes)}, actually: {algo!r}")
    return classes[algo]


def load_pretrained(name: str) -> BaseAlgorithm:
    """The shipped model ``name``, on the CPU, after checking its file against its card's SHA-256.

    :param name: one of :data:`MODELS`.
    :raises ValueError: the file's SHA-256 differs from the card's (nothing is unpickled).
    """
    path = _path(name)
    card = model_card(name)
    expected = card.get("sha256")
    actual = file_sha256(path)
    if expected != actual:
        raise ValueError(
            f"The model file of {name!r} ({path}) does not match its card: SHA-256 expected "
            f"{expected}, actually {actual}; it was changed after training, so it is not unpickled "
            f"(loading a model runs the code it contains)"
        )
    return _algorithm(card["config"]["algo"]).load(path, device="cpu")


def load_model(path: Path | str, *, trusted: bool = False, algo: str = "ppo") -> BaseAlgorithm:
    """Any SB3 model file, on the CPU: only with ``trusted=True``.

    Unpickling a ``.zip`` runs whatever code it contains; pass ``trusted=True`` only for files
    whose origin you trust as you would trust code (your own training runs). The shipped models
    are loaded, verified, by :func:`load_pretrained`.

    :param path: the model's ``.zip``.
    :param trusted: you vouch for the file.
    :param algo: the algorithm it was trained with (``"ppo"``, ``"ppo-lagrangian"`` or ``"sac"``).
    """
    if trusted is not True:
        raise ValueError(
            f"Refusing to load {str(path)!r}: loading a model unpickles it, which runs any code it "
            f"contains. Pass `trusted=True` if you trust the file's origin as you would trust code "
            f"(or use `load_pretrained` for a shipped model, which is checked against its SHA-256)"
        )
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"No model file at {path}")
    return _algorithm(algo).load(path, device="cpu")


def model_card(name: str) -> dict[str, Any]:
    """The card of model ``name``: configuration, command, hyperparameters, versions, training
    time, evaluations, SHA-256.

    :param name: one of :data:`MODELS`.
    """
    return json.loads(_path(name).with_suffix(".json").read_text(encoding="utf-8"))
