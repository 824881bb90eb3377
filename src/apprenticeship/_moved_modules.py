"""The old paths of modules that moved into ``tabular/``, ``data/`` and ``envs/``, kept importable.

``import apprenticeship.mdp`` (or ``from apprenticeship.mdp import TabularMDP``) still works: a
small finder on ``sys.meta_path`` maps the old name to the new module, warns with a
:class:`~apprenticeship.errors.ApprenticeshipDeprecationWarning` (a ``DeprecationWarning``)
naming the new path, and hands back the new module itself, so the two names give one module
object (one ``TabularMDP`` class, one set of module globals).
Registering the finder imports nothing: the new module is imported only when an old path is.
The old paths go away in the next release.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from collections.abc import Sequence
from types import FrameType, ModuleType

from apprenticeship.errors import ApprenticeshipDeprecationWarning

#: Old module path -> new module path.
MOVED_MODULES: dict[str, str] = {
    "apprenticeship.mdp": "apprenticeship.tabular.mdp",
    "apprenticeship.rewards": "apprenticeship.tabular.rewards",
    "apprenticeship.policies": "apprenticeship.tabular.policies",
    "apprenticeship.transitions": "apprenticeship.tabular.transitions",
    "apprenticeship.tabular_features": "apprenticeship.tabular._features",
    "apprenticeship.demonstrations": "apprenticeship.data.demonstrations",
    "apprenticeship.interop": "apprenticeship.data.interop",
    "apprenticeship.storage": "apprenticeship.data.storage",
    "apprenticeship.network_policies": "apprenticeship.envs.policies",
}


def _caller_stacklevel() -> int:
    """The ``stacklevel`` that points a warning at the caller's frame.

    That is the first frame outside the import system and this package's ``__getattr__``
    (``warnings`` skips the frames of ``importlib._bootstrap`` without counting them).
    """
    frame: FrameType | None = sys._getframe(1)
    level = 1
    while frame is not None:
        filename = frame.f_code.co_filename
        if not ("importlib" in filename and "_bootstrap" in filename):
            if frame.f_globals.get("__name__") not in {__name__, "importlib", "apprenticeship"}:
                break
            level += 1
        frame = frame.f_back
    return level


class _MovedModuleLoader(importlib.abc.Loader):
    """Loads an old path as the module at its new path (imported, not copied)."""

    def __init__(self, new_name: str) -> None:
        self.new_name = new_name
        self._new_spec: importlib.machinery.ModuleSpec | None = None

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        warnings.warn(
            f"{spec.name} moved to {self.new_name}; import it from there (the old path goes "
            "away in the next release)",
            ApprenticeshipDeprecationWarning,
            stacklevel=_caller_stacklevel(),
        )
        module = importlib.import_module(self.new_name)
        self._new_spec = module.__spec__
        return module

    def exec_module(self, module: ModuleType) -> None:
        # The import system set ``__spec__`` to the old path's spec: give the module its own back.
        module.__spec__ = self._new_spec


class MovedModuleFinder(importlib.abc.MetaPathFinder):
    """Finds the old paths of :data:`MOVED_MODULES` and nothing else."""

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        new_name = MOVED_MODULES.get(fullname)
        if new_name is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, _MovedModuleLoader(new_name))


def register_moved_modules() -> None:
    """Put :class:`MovedModuleFinder` on ``sys.meta_path`` once (called on import)."""
    if not any(isinstance(finder, MovedModuleFinder) for finder in sys.meta_path):
        sys.meta_path.append(MovedModuleFinder())


def moved_module(name: str) -> ModuleType:
    """The module ``apprenticeship.<name>`` for an old top-level name.

    This is the package's ``__getattr__``: the module is imported through its old path, so it
    warns; any other name raises ``AttributeError``.
    """
    old_name = f"apprenticeship.{name}"
    if old_name not in MOVED_MODULES:
        raise AttributeError(f"module 'apprenticeship' has no attribute {name!r}")
    return importlib.import_module(old_name)
