"""The deep methods' policies as JSON and arrays, so a run's mixture can be rebuilt exactly.

A saved component is one of

* a :class:`~apprenticeship.envs.policies.FrozenPolicy`: the class of its stable-baselines3
  network (one of :data:`NETWORK_CLASSES`), the network's constructor settings as JSON (layer
  sizes, activation and optimiser by name), its observation and action spaces, its parameters
  as arrays and the frozen observation statistics it acts behind, if any;
* a :class:`~apprenticeship.envs.policies.RandomPolicy`: its action space and seed.

Loading builds the network from those settings (never from the file's code: nothing is
unpickled) and copies the arrays into it (``load_state_dict(strict=True)``); anything that does
not fit raises :class:`~apprenticeship.errors.CheckpointFormatError`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from apprenticeship.data.storage import CommittedDirectory, DirectoryWriter
from apprenticeship.envs.policies import FrozenPolicy, ObservationNormalizer, RandomPolicy
from apprenticeship.errors import CheckpointFormatError

__all__ = ["NETWORK_CLASSES", "load_policies", "rebuild_network", "stage_policies"]

#: The stable-baselines3 policy networks a component may hold, by class name.
NETWORK_CLASSES = {
    "ActorCriticPolicy": "stable_baselines3.common.policies",
    "SACPolicy": "stable_baselines3.sac.policies",
    "DQNPolicy": "stable_baselines3.dqn.policies",
}
COMPONENTS_FORMAT = "apprenticeship.policy_components"
_MAX_BYTES = 2**30
#: Constructor arguments rebuilt from the spaces or from names, not stored as plain JSON.
_SPACES = ("observation_space", "action_space")


def stage_policies(writer: DirectoryWriter, policies: Sequence[Any], prefix: str) -> None:
    """Stage every policy in ``writer``.

    ``{prefix}components.json`` and one ``{prefix}{i}.npz`` per policy (its parameters, spaces
    and statistics).

    Raises:
        TypeError: a policy that is neither a ``FrozenPolicy`` of a supported network nor a
            ``RandomPolicy``.
    """
    described = []
    for index, policy in enumerate(policies):
        arrays: dict[str, np.ndarray] = {}
        described.append(_describe(policy, arrays))
        writer.add_npz(f"{prefix}{index}.npz", arrays)
    writer.add_json(
        f"{prefix}components.json",
        {"format": COMPONENTS_FORMAT, "version": 1, "components": described},
    )


def _describe(policy: Any, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    if isinstance(policy, RandomPolicy):
        return {"kind": "random", "seed": policy.seed,
                "action_space": _space(policy.action_space, "action", arrays)}  # fmt: skip
    if not isinstance(policy, FrozenPolicy):
        raise TypeError(f"cannot save a {type(policy).__name__} as a deep run's component")
    network = policy.network
    name = type(network).__name__
    if name not in NETWORK_CLASSES:
        raise TypeError(f"cannot save a {name} network: supported are {sorted(NETWORK_CLASSES)}")
    settings = {}
    for key, value in network._get_constructor_parameters().items():
        if key in _SPACES:
            settings[key] = _space(value, key.split("_")[0], arrays)
        elif key == "lr_schedule":
            continue
        elif isinstance(value, type):
            if key == "features_extractor_class" and value.__name__ != "FlattenExtractor":
                raise TypeError(f"cannot save a network with a {value.__name__}")
            settings[key] = {"class": value.__name__}
        else:
            settings[key] = value
    for key, tensor in network.state_dict().items():
        arrays[f"parameter/{key}"] = tensor.detach().cpu().numpy().copy()
    description: dict[str, Any] = {
        "kind": "network",
        "network": name,
        "settings": settings,
        "deterministic": policy.deterministic,
        "normalizer": None,
    }
    normalizer = policy.observation_normalizer
    if normalizer is not None:
        arrays["normalizer/mean"], arrays["normalizer/scale"] = normalizer.mean, normalizer.scale
        description["normalizer"] = {"clip": normalizer.clip}
    return description


def _space(space: Any, name: str, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    if isinstance(space, gym.spaces.Discrete):
        return {"space": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, gym.spaces.Box):
        arrays[f"{name}/low"], arrays[f"{name}/high"] = space.low, space.high
        return {"space": "Box", "dtype": str(space.dtype)}
    raise TypeError(f"cannot save a policy over a {type(space).__name__} space (Box, Discrete)")


# ---------------------------------------------------------------------- loading
def load_policies(committed: CommittedDirectory, prefix: str) -> list[Any]:
    """The policies :func:`stage_policies` committed under ``prefix``, rebuilt.

    Raises:
        CheckpointFormatError: naming what is missing, damaged or does not fit.
    """
    name = f"{prefix}components.json"
    if name not in committed:
        raise CheckpointFormatError(
            f"{committed.folder} holds no saved components ({name}): it was written before "
            "deep runs saved every policy; run it again"
        )
    description = committed.read_json(name)
    if not isinstance(description, dict) or description.get("format") != COMPONENTS_FORMAT:
        raise CheckpointFormatError(f"{committed.folder / name} is not a {COMPONENTS_FORMAT} file")
    components = description.get("components")
    if not isinstance(components, list):
        raise CheckpointFormatError(f"{committed.folder / name}: 'components' is not a list")
    policies = []
    for index, component in enumerate(components):
        arrays = committed.read_npz(f"{prefix}{index}.npz", budget=_MAX_BYTES)
        try:
            policies.append(_rebuild(component, arrays))
        except CheckpointFormatError:
            raise
        except Exception as error:  # wrong structure, shapes or names
            raise CheckpointFormatError(
                f"{committed.folder / name}: component {index} cannot be rebuilt "
                f"({type(error).__name__}: {error})"
            ) from error
    return policies


def _rebuild(component: Any, arrays: dict[str, np.ndarray]) -> Any:
    if not isinstance(component, dict) or component.get("kind") not in ("random", "network"):
        raise CheckpointFormatError("a component is neither 'random' nor 'network'")
    if component["kind"] == "random":
        seed = component.get("seed")
        if type(seed) is not int:
            raise CheckpointFormatError("a random component has no integer seed")
        return RandomPolicy(_rebuilt_space(component["action_space"], "action", arrays), seed)
    network = rebuild_network(component["network"], component["settings"], arrays)
    normalizer = None
    if component.get("normalizer") is not None:
        normalizer = ObservationNormalizer.from_scale(
            arrays["normalizer/mean"], arrays["normalizer/scale"],
            float(component["normalizer"]["clip"]),
        )  # fmt: skip
    return FrozenPolicy(
        network, deterministic=bool(component.get("deterministic", True)),
        observation_normalizer=normalizer,
    )  # fmt: skip


def rebuild_network(name: str, settings: dict[str, Any], arrays: dict[str, np.ndarray]) -> Any:
    """An SB3 policy network of class ``name`` built from stored ``settings``.

    It holds the stored parameters and is in evaluation mode.
    """
    import importlib

    import torch

    if name not in NETWORK_CLASSES:
        raise CheckpointFormatError(f"unknown network class {name!r}")
    network_class = getattr(importlib.import_module(NETWORK_CLASSES[name]), name)
    options: dict[str, Any] = {}
    for key, value in settings.items():
        if key in _SPACES:
            options[key] = _rebuilt_space(value, key.split("_")[0], arrays)
        elif isinstance(value, dict) and set(value) == {"class"}:
            options[key] = _named_class(key, str(value["class"]))
        else:
            options[key] = value
    network = network_class(**options, lr_schedule=lambda _: 0.0)
    state = {
        key.removeprefix("parameter/"): torch.from_numpy(np.array(value))
        for key, value in arrays.items()
        if key.startswith("parameter/")
    }
    network.load_state_dict(state, strict=True)
    network.set_training_mode(False)
    return network


def _named_class(key: str, name: str) -> type:
    """An activation, optimiser or feature extractor class by its name (nothing else)."""
    import torch
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if key == "features_extractor_class" and name == "FlattenExtractor":
        return FlattenExtractor
    home = {"activation_fn": torch.nn, "optimizer_class": torch.optim}.get(key)
    candidate = getattr(home, name, None) if home is not None else None
    base = torch.nn.Module if key == "activation_fn" else torch.optim.Optimizer
    if not (isinstance(candidate, type) and issubclass(candidate, base)):
        raise CheckpointFormatError(f"{key} {name!r} is not a torch class this loader builds")
    return candidate


def _rebuilt_space(value: Any, name: str, arrays: dict[str, np.ndarray]) -> gym.Space[Any]:
    if not isinstance(value, dict) or value.get("space") not in ("Box", "Discrete"):
        raise CheckpointFormatError(f"the {name} space is neither a Box nor Discrete")
    if value["space"] == "Discrete":
        return gym.spaces.Discrete(int(value["n"]), start=int(value.get("start", 0)))
    return gym.spaces.Box(
        arrays[f"{name}/low"], arrays[f"{name}/high"], dtype=np.dtype(str(value["dtype"]))
    )
