"""Gymnasium registration of the library's environments, without importing gymnasium early.

``import apprenticeship`` calls :func:`register_when_gymnasium_loads`: if gymnasium is already
imported the environments are registered at once; otherwise a small import hook registers them
right after gymnasium's own import finishes, so ``gym.make("apprenticeship/Highway-v0")`` works
in either import order while ``import apprenticeship`` itself stays numpy and scipy only.
Registration stores entry-point strings only: the environment modules are imported by the first
``gym.make``. Gymnasium's ``module:EnvId`` form (``"apprenticeship:apprenticeship/Highway-v0"``)
works too.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys
from collections.abc import Sequence
from types import ModuleType
from typing import Any

#: ``(id, entry point, max_episode_steps, kwargs)`` of every environment the library registers.
ENVIRONMENTS: tuple[tuple[str, str, int, dict[str, Any]], ...] = (
    ("apprenticeship/Highway-v0", "apprenticeship.envs.highway:HighwayEnv", 1200, {}),
    (
        "apprenticeship/HighwayVector-v0",
        "apprenticeship.envs.highway:HighwayEnv",
        1200,
        {"observation_type": "vector"},
    ),
)


def register_environments() -> None:
    """Register :data:`ENVIRONMENTS` with gymnasium (idempotent; imports gymnasium)."""
    from gymnasium.envs.registration import register, registry

    for env_id, entry_point, max_steps, kwargs in ENVIRONMENTS:
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point, max_episode_steps=max_steps, kwargs=kwargs)


class _RegisterAfterImport(importlib.abc.MetaPathFinder):
    """Finds nothing itself: wraps gymnasium's loader so that registration follows its import."""

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)  # one use; also keeps the lookup below from recursing
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        loader = None if spec is None else spec.loader
        if spec is None or not isinstance(loader, importlib.abc.Loader):
            return spec
        original = loader.exec_module

        def exec_module(module: ModuleType) -> None:
            original(module)
            register_environments()

        loader.exec_module = exec_module  # type: ignore[method-assign]
        return spec


def register_when_gymnasium_loads() -> None:
    """Register now if gymnasium is imported, else as soon as it is (called on import)."""
    if "gymnasium" in sys.modules:
        register_environments()
    elif not any(isinstance(finder, _RegisterAfterImport) for finder in sys.meta_path):
        sys.meta_path.insert(0, _RegisterAfterImport())
