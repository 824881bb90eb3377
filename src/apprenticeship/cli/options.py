"""Command-line options generated from a settings dataclass, and the settings read back.

Each field of :class:`~apprenticeship.inner_loops.sb3_settings.StableBaselinesSettings` carries
its flags and help in its metadata (:func:`~apprenticeship.inner_loops.sb3_settings.setting`);
:func:`add_settings_options` turns every field into one option (its destination the field's
name, its type from the annotation), and :func:`settings_values` reads the fields back from the
parsed arguments. A new setting therefore needs no edit here.
"""

from __future__ import annotations

import argparse
import json
import re
import types
import typing
from dataclasses import MISSING, Field, fields
from typing import Any

from apprenticeship.inner_loops.sb3_settings import StableBaselinesSettings, setting_flags


def json_object(text: str) -> dict[str, Any]:
    """The type of a JSON-object option (``--learner-kwargs '{"n_steps": 64}'``)."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"must be a JSON object ({error})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object, got {text!r}")
    return value


def field_default(item: Field[Any]) -> Any:
    """A field's default on the command line.

    Its ``command_line_default`` where it has one
    (:func:`~apprenticeship.inner_loops.sb3_settings.setting`), else its value (a fresh one for
    a ``default_factory``).
    """
    if "command_line_default" in item.metadata:
        return item.metadata["command_line_default"]
    if item.default_factory is not MISSING:
        return item.default_factory()
    return item.default


def _option_keywords(item: Field[Any], annotation: Any) -> dict[str, Any]:
    """``add_argument``'s keywords for a field of type ``annotation``."""
    keywords: dict[str, Any] = {
        "dest": item.name,
        "default": field_default(item),
        "help": item.metadata["help"],
    }
    flag = setting_flags(item)[0]
    keywords["metavar"] = item.metadata.get("metavar") or flag.lstrip("-").upper().replace("-", "_")
    arguments = [argument for argument in typing.get_args(annotation) if argument is not type(None)]
    if typing.get_origin(annotation) in (typing.Union, types.UnionType) and len(arguments) == 1:
        annotation = arguments[0]  # X | None: the option's type is X, its default None
    origin = typing.get_origin(annotation)
    if annotation is bool:
        keywords["action"] = argparse.BooleanOptionalAction
        del keywords["metavar"]
    elif origin is typing.Literal:
        keywords["choices"] = list(typing.get_args(annotation))
        del keywords["metavar"]
    elif annotation in (int, float):
        keywords["type"] = annotation
    elif annotation is dict or origin is dict:
        keywords["type"] = json_object
    else:
        raise TypeError(f"no command-line type for the setting {item.name} ({annotation})")
    return keywords


def add_settings_options(
    group: Any, settings_class: type[StableBaselinesSettings] = StableBaselinesSettings
) -> None:
    """Add one option per field of ``settings_class`` to ``group``, in field order.

    ``group`` is a parser or an argument group.
    """
    hints = typing.get_type_hints(settings_class)
    for item in fields(settings_class):
        group.add_argument(*setting_flags(item), **_option_keywords(item, hints[item.name]))


def settings_values(
    args: argparse.Namespace,
    settings_class: type[StableBaselinesSettings] = StableBaselinesSettings,
) -> dict[str, Any]:
    """The settings fields of parsed arguments, by name (as the command line gives them)."""
    return {item.name: getattr(args, item.name) for item in fields(settings_class)}


def changed_settings(
    args: argparse.Namespace,
    settings_class: type[StableBaselinesSettings] = StableBaselinesSettings,
) -> list[str]:
    """The first flag of each settings field whose parsed value is not its default."""
    return [
        setting_flags(item)[0]
        for item in fields(settings_class)
        if getattr(args, item.name) != field_default(item)
    ]


def with_flags(
    message: str, settings_class: type[StableBaselinesSettings] = StableBaselinesSettings
) -> str:
    """``message`` (from the settings' validation) with each field name spelled as its flag.

    The command line's error then names the option to change.
    """
    for item in fields(settings_class):
        message = re.sub(
            rf"(?<![\w-]){re.escape(item.name)}(?![\w'])", setting_flags(item)[0], message
        )
    return message
