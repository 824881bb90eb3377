"""Optional dependencies: one error and one helper for every lazy import of an extra.

Everything beyond numpy and scipy is optional (``pyproject.toml``'s extras) and imported only
where it is needed, through :func:`require_extra`. A missing one raises
:class:`MissingExtraError` (an :class:`ImportError`, so ``except ImportError`` still catches it)
whose message names what needed it and the ``pip install`` that fixes it; the command line
prints that one line and exits with status 2 (:func:`missing_extra`).
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from types import ModuleType

from apprenticeship.errors import MissingExtraError

__all__ = ["EXTRAS", "MissingExtraError", "extra_available", "missing_extra", "require_extra"]

#: The extra that provides each optional top-level module (``pip install 'apprenticeship[X]'``).
EXTRAS = {
    "matplotlib": "plots",
    "PIL": "plots",  # Pillow comes with matplotlib
    "torch": "deep",
    "stable_baselines3": "deep",
    "ray": "ray",
    "rich": "cli",
    "minari": "minari",
    "pandas": "pandas",
    "starlette": "playground",
    "uvicorn": "playground",
    "highway_env": "highway",
    "clarabel": "lp",
}


def _message(module: str, extra: str, purpose: str, reason: str = "") -> str:
    detail = f" ({reason})" if reason else ""
    return (
        f"{purpose} needs {module.split('.')[0]}, which is not installed{detail}; install the "
        f"'{extra}' extra: pip install 'apprenticeship[{extra}]'"
    )


def require_extra(module: str, purpose: str, extra: str | None = None) -> ModuleType:
    """Import ``module`` (e.g. ``"matplotlib.pyplot"``) or raise :class:`MissingExtraError`.

    Args:
        module: the dotted module name to import.
        purpose: what needs it, for the message (e.g. ``"apprenticeship plot"``).
        extra: the extra that provides it; default looked up in :data:`EXTRAS`.

    Returns:
        The imported module.

    Example:
        >>> from apprenticeship._extras import require_extra
        >>> require_extra("json", "this example", extra="none").__name__
        'json'
    """
    top = module.split(".")[0]
    chosen = extra if extra is not None else EXTRAS.get(top, top)
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as error:
        if error.name is None or error.name.split(".")[0] != top:
            raise  # the extra is there but something it imports is broken: not ours to hide
        raise MissingExtraError(_message(module, chosen, purpose, str(error))) from error


def extra_available(module: str) -> bool:
    """Whether ``module``'s top-level package is installed (without importing it).

    Example:
        >>> from apprenticeship._extras import extra_available
        >>> extra_available("json"), extra_available("no_such_module_here")
        (True, False)
    """
    top = module.split(".")[0]
    if top in sys.modules:  # imported already, or blocked (None)
        return sys.modules[top] is not None
    try:
        return importlib.util.find_spec(top) is not None
    except (ImportError, ValueError):
        return False


def missing_extra(error: ImportError) -> str | None:
    """The one-line message for an import error caused by a missing extra, else ``None``.

    A :class:`MissingExtraError` carries its own message; a plain ``ModuleNotFoundError`` of
    one of the :data:`EXTRAS` modules (an import that did not go through
    :func:`require_extra`) gets the same kind of message. Any other import error is a bug or a
    broken installation and gets ``None`` (let it be raised).

    Example:
        >>> from apprenticeship._extras import missing_extra
        >>> missing_extra(ModuleNotFoundError("No module named 'ray'", name="ray"))
        "this command needs ray, which is not installed (No module named 'ray'); install the 'ray' extra: pip install 'apprenticeship[ray]'"
    """  # noqa: E501
    if isinstance(error, MissingExtraError):
        return str(error)
    if isinstance(error, ModuleNotFoundError) and error.name is not None:
        top = error.name.split(".")[0]
        if top in EXTRAS:
            return _message(top, EXTRAS[top], "this command", str(error))
    return None
