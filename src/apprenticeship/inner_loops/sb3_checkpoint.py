"""Checkpoints of the stable-baselines3 inner loop as JSON and arrays: nothing needs pickle.

SB3's own ``model.save``/``PPO.load`` keep part of the model as cloudpickle, so loading a
tampered ``model.zip`` runs arbitrary code. A checkpoint here holds instead:

* ``inner_loop.json``: the call count, the loop's settings
  (:class:`~apprenticeship.inner_loops.sb3_settings.StableBaselinesSettings`, with its
  ``gamma`` and ``seed``), the call at which the model was built (its
  seed), the model's counters (``num_timesteps`` and the like, plain numbers), its action
  space's random state, and the *structure* of its parameter and optimiser state dictionaries,
  with every tensor replaced by an index;
* ``parameters.npz``: those tensors, as numeric arrays (read within a budget, no pickle);
* ``normalization.npz``: ``VecNormalize``'s running statistics, with ``normalize=True``;
* ``replay_buffer.npz``: the filled part of an off-policy learner's replay buffer, with
  ``relabel_replay_buffer=True`` (the buffer then carries over between iterations).

Loading rebuilds the model from the inner loop's own settings (never from the file) and copies
the arrays into its networks and optimisers (SB3's ``set_parameters`` with tensors we built);
anything that does not fit raises :class:`CheckpointFormatError`: the version; every tensor's
shape and dtype against the rebuilt model's (an optimiser's moments against their parameters);
every value finite; the counters integers in ``[0, 2**53]`` or finite floats (exploration and
progress in ``[0, 1]``); the replay buffer's discrete observations and actions inside their
spaces, its flags 0 or 1. So does a loop whose settings differ from the stored ones (a resumed
run must train as the original did). The files are committed under one manifest
(:mod:`apprenticeship.data.storage`), so a kill leaves the old checkpoint or the new one.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from apprenticeship.data.storage import CommittedDirectory, DirectoryWriter
from apprenticeship.errors import CheckpointFormatError as CheckpointFormatError

CHECKPOINT_KIND = "sb3 checkpoint"
CHECKPOINT_FORMAT = "apprenticeship.sb3_checkpoint"
CHECKPOINT_VERSION = 1
#: The largest counter a checkpoint may hold (every integer up to it is a float exactly).
MAX_COUNTER = 2**53
#: The counters that are fractions.
FRACTION_COUNTERS = ("_current_progress_remaining", "exploration_rate")
#: The model's counters a resumed run needs to continue exactly (those SB3 defines).
MODEL_COUNTERS = (
    "num_timesteps",
    "_total_timesteps",
    "_num_timesteps_at_start",
    "_n_updates",
    "_n_calls",
    "_episode_num",
    "_current_progress_remaining",
    "exploration_rate",
)
_MAX_PARAMETER_BYTES = 2**30
#: The replay buffer's arrays a checkpoint keeps (SB3's ``ReplayBuffer`` attributes).
BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


# ---------------------------------------------------------------------- saving
def stage_checkpoint(inner: Any, writer: DirectoryWriter, prefix: str = "") -> None:
    """Stage ``inner``'s checkpoint files in ``writer`` under ``prefix``."""
    arrays: dict[str, np.ndarray] = {}
    description: dict[str, Any] = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "calls": inner.calls,
        "learner": inner.settings.learner,
        "settings": {**inner.settings.description(), "gamma": inner.gamma, "seed": inner.seed},
        "model": None,
    }
    model = inner.model
    if model is not None:
        state_dicts, variables = model._get_torch_save_params()  # SB3's list of what to save
        parameters = model.get_parameters()
        description["model"] = {
            "built_at": inner.model_built_at,
            "counters": {
                name: _plain(getattr(model, name))
                for name in MODEL_COUNTERS
                if hasattr(model, name)
            },
            "action_space_random": _random_state(model.action_space),
            "state_dicts": {name: _flatten(parameters[name], arrays) for name in state_dicts},
            "variables": {name: _flatten(_attribute(model, name), arrays) for name in variables},
        }
        writer.add_npz(prefix + "parameters.npz", arrays)
        if _keeps_buffer(inner):
            buffer = model.replay_buffer
            rows = buffer.size()
            writer.add_npz(
                prefix + "replay_buffer.npz",
                {
                    **{name: getattr(buffer, name)[:rows] for name in BUFFER_ARRAYS},
                    "position": np.asarray(buffer.pos, np.int64),
                    "full": np.asarray(buffer.full, np.bool_),
                },
            )
    if inner.settings.normalize:
        statistics = {}
        for key, running in _normalization_statistics(inner.training_envs):
            statistics.update({f"{key}_mean": np.asarray(running.mean, np.float64),
                               f"{key}_var": np.asarray(running.var, np.float64),
                               f"{key}_count": np.asarray(running.count, np.float64)})  # fmt: skip
        writer.add_npz(prefix + "normalization.npz", statistics)
    writer.add_json(prefix + "inner_loop.json", description)


def _normalization_statistics(envs: Any) -> list[tuple[str, Any]]:
    """``VecNormalize``'s running statistics by key.

    Returns, and observations where it normalises them (a ``Box`` space; a ``Discrete`` one has
    none).
    """
    keys = (("obs", "obs_rms"), ("ret", "ret_rms")) if envs.norm_obs else (("ret", "ret_rms"),)
    return [(key, getattr(envs, name)) for key, name in keys]


def _keeps_buffer(inner: Any) -> bool:
    return bool(inner.settings.relabel_replay_buffer) and (
        getattr(inner.model, "replay_buffer", None) is not None
    )


def _plain(value: Any) -> Any:
    """A counter as a JSON number."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    return float(value)


def _random_state(space: Any) -> Any:
    generator = getattr(space, "_np_random", None)
    return None if generator is None else generator.bit_generator.state


def _attribute(model: Any, dotted: str) -> Any:
    value = model
    for part in dotted.split("."):
        value = getattr(value, part)
    return value


def _flatten(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    """``value`` (nested dicts, lists, numbers and tensors) as JSON, tensors moved to arrays."""
    import torch

    if isinstance(value, torch.Tensor):
        key = f"t{len(arrays)}"
        arrays[key] = value.detach().cpu().numpy().copy()
        return {"tensor": key}
    if isinstance(value, dict):
        return {"dict": [[key, _flatten(item, arrays)] for key, item in value.items()]}
    if isinstance(value, (list, tuple)):
        kind = "list" if isinstance(value, list) else "tuple"
        return {kind: [_flatten(item, arrays) for item in value]}
    if value is None or isinstance(value, (bool, int, float, str)):
        return {"value": value}
    raise TypeError(f"cannot store a {type(value).__name__} in a checkpoint")


# ---------------------------------------------------------------------- loading
def restore_checkpoint(
    inner: Any, committed: CommittedDirectory, prefix: str = "", calls: int | None = None
) -> None:
    """Restore ``inner`` from the files :func:`stage_checkpoint` committed.

    Raises:
        CheckpointFormatError: naming what is missing, damaged or does not fit.
    """
    label = f"{committed.folder / prefix}"
    name = prefix + "inner_loop.json"
    if name not in committed:
        raise CheckpointFormatError(f"{label} holds no inner-loop checkpoint ({name})")
    description = committed.read_json(name)
    if not isinstance(description, dict) or description.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointFormatError(f"{label}: {name} is not an {CHECKPOINT_FORMAT} file")
    if description.get("version") != CHECKPOINT_VERSION:
        raise CheckpointFormatError(
            f"{label}: {name} is of version {str(description.get('version'))[:20]}; this library "
            f"reads version {CHECKPOINT_VERSION}: start the run again"
        )
    stored_calls = description.get("calls")
    # each call seeds SB3 with ``seed + calls``, which NumPy's legacy seeding takes below 2**32
    if type(stored_calls) is not int or not 0 <= stored_calls < 2**32 - max(inner.seed, 0):
        raise CheckpointFormatError(f"{label}: the checkpoint has no valid call count ('calls')")
    if calls is not None and stored_calls != calls:
        raise CheckpointFormatError(
            f"{label}: the checkpoint has {stored_calls} inner-loop calls but the saved history "
            f"needs {calls}; the run directory is inconsistent: start the run again"
        )
    if description.get("learner") != inner.settings.learner:
        raise CheckpointFormatError(
            f"{label}: the checkpoint is of learner {description.get('learner')!r}, not "
            f"{inner.settings.learner!r}"
        )
    _check_settings(inner, description.get("settings"), label)
    model = description.get("model")
    if model is None and stored_calls > 0 and inner.settings.warm_start:
        raise CheckpointFormatError(f"{label}: the checkpoint of a trained run holds no model")
    try:
        if model is not None:
            _restore_model(inner, committed, prefix, model)
        if inner.settings.normalize:
            _restore_normalization(inner, committed, prefix)
    except CheckpointFormatError:
        raise
    except Exception as error:  # wrong structure, shapes or dtypes for this model
        raise CheckpointFormatError(
            f"{label}: the checkpoint does not fit this inner loop ({type(error).__name__}: "
            f"{error})"
        ) from error
    inner.calls = stored_calls


def _check_settings(inner: Any, stored: Any, label: str) -> None:
    """Refuse a loop whose settings (or ``gamma``, ``seed``) differ from the checkpoint's.

    The error names the first field that differs; a checkpoint without settings (an older one)
    is not compared.
    """
    if stored is None:
        return
    if not isinstance(stored, dict):
        raise CheckpointFormatError(f"{label}: the checkpoint's settings are malformed")
    current = {**inner.settings.description(), "gamma": inner.gamma, "seed": inner.seed}
    for name, value in current.items():
        if name in stored and stored[name] != value:
            raise CheckpointFormatError(
                f"{label}: the run was saved with {name}={stored[name]!r}, not {value!r}; "
                f"resume with the same {name} (or start a new run)"
            )


def _restore_model(inner: Any, committed: CommittedDirectory, prefix: str, model: Any) -> None:
    if not isinstance(model, dict) or type(model.get("built_at")) is not int:
        raise CheckpointFormatError("the checkpoint's model description is malformed")
    arrays = committed.read_npz(prefix + "parameters.npz", budget=_MAX_PARAMETER_BYTES)
    for key in ("state_dicts", "variables", "counters"):
        if not isinstance(model.get(key), dict):
            raise CheckpointFormatError(f"the checkpoint's model has no {key} object")
    check_arrays_finite(arrays)
    rebuilt = inner.new_model(model["built_at"])
    expected = rebuilt.get_parameters()
    if set(model["state_dicts"]) != set(expected):
        raise CheckpointFormatError(
            f"the checkpoint's state dictionaries {sorted(model['state_dicts'])[:8]} are not "
            f"those of this inner loop's model {sorted(expected)}"
        )
    state_dicts = {key: _unflatten(value, arrays) for key, value in model["state_dicts"].items()}
    for key, state in state_dicts.items():
        check_state_dict(key, state, expected[key], _attribute(rebuilt, key))
    rebuilt.set_parameters(state_dicts, exact_match=True, device="cpu")
    import torch

    with torch.no_grad():
        for key, value in model["variables"].items():
            target, stored = _attribute(rebuilt, key), _unflatten(value, arrays)
            check_tensor_like(key, stored, target)
            target.copy_(stored)
    for key, value in model["counters"].items():
        if key not in MODEL_COUNTERS:
            raise CheckpointFormatError(f"the checkpoint's counter {key!r} is not one SB3 defines")
        check_counter(key, value)
        setattr(rebuilt, key, value)
    state = model.get("action_space_random")
    if state is not None:
        rebuilt.action_space.np_random.bit_generator.state = state
    inner.model = rebuilt
    if _keeps_buffer(inner):
        _restore_buffer(rebuilt.replay_buffer, committed, prefix + "replay_buffer.npz")


def _restore_buffer(buffer: Any, committed: CommittedDirectory, name: str) -> None:
    if name not in committed:
        raise CheckpointFormatError(f"a relabel_replay_buffer=True checkpoint needs {name}")
    stored = committed.read_npz(name, budget=_MAX_PARAMETER_BYTES)
    position, full = stored.get("position"), stored.get("full")
    if position is None or full is None or position.shape != () or full.shape != ():
        raise CheckpointFormatError(f"{name}: the buffer's position is missing")
    if position.dtype.kind not in "iu" or full.dtype != np.bool_:
        raise CheckpointFormatError(f"{name}: position must be an integer and full a bool")
    if not 0 <= int(position) < buffer.buffer_size:
        raise CheckpointFormatError(f"{name}: the position {int(position)} is out of range")
    rows = buffer.buffer_size if bool(full) else int(position)
    for key in BUFFER_ARRAYS:
        target = getattr(buffer, key)
        value = stored.get(key)
        if value is None or value.shape != (rows, *target.shape[1:]):
            raise CheckpointFormatError(f"{name}: {key} is missing or has the wrong shape")
        check_buffer_values(name, key, value, buffer)
        target[:rows] = value
    buffer.pos, buffer.full = int(position), bool(full)


def _unflatten(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    import torch

    if not isinstance(value, dict) or len(value) != 1:
        raise CheckpointFormatError("the checkpoint's parameter structure is malformed")
    ((kind, content),) = value.items()
    if kind == "tensor":
        if content not in arrays:
            raise CheckpointFormatError(f"parameters.npz has no array {content!r}")
        return torch.from_numpy(np.array(arrays[content]))
    if kind == "dict" and isinstance(content, list):
        entries = {}
        for pair in content:
            if not isinstance(pair, list) or len(pair) != 2 or not isinstance(pair[0], (int, str)):
                raise CheckpointFormatError("the checkpoint's parameter structure is malformed")
            entries[pair[0]] = _unflatten(pair[1], arrays)
        return entries
    if kind in ("list", "tuple") and isinstance(content, list):
        items = [_unflatten(item, arrays) for item in content]
        return items if kind == "list" else tuple(items)
    if kind == "value" and (content is None or isinstance(content, (bool, int, float, str))):
        return content
    raise CheckpointFormatError("the checkpoint's parameter structure is malformed")


def _restore_normalization(inner: Any, committed: CommittedDirectory, prefix: str) -> None:
    name = prefix + "normalization.npz"
    if name not in committed:
        raise CheckpointFormatError(f"a normalize=True checkpoint needs {name}")
    stored = committed.read_npz(name)
    envs = inner.training_envs
    for key, statistics in _normalization_statistics(envs):
        mean, var = stored.get(f"{key}_mean"), stored.get(f"{key}_var")
        count = stored.get(f"{key}_count")
        shape = np.shape(statistics.mean)
        if (
            mean is None
            or var is None
            or count is None
            or mean.shape != shape
            or (var.shape != shape or count.shape != ())
        ):
            raise CheckpointFormatError(f"{name}: the {key} statistics have the wrong shapes")
        if not (np.isfinite(mean).all() and np.isfinite(var).all() and (var >= 0).all()):
            raise CheckpointFormatError(f"{name}: the {key} statistics are not finite")
        statistics.mean, statistics.var, statistics.count = mean, var, float(count)


# ---------------------------------------------------------------------- validation
def check_arrays_finite(arrays: dict[str, np.ndarray]) -> None:
    """Every stored tensor is numeric and finite (a NaN weight would poison the training)."""
    for key, array in arrays.items():
        if array.dtype.kind not in "biuf":
            raise CheckpointFormatError(f"parameters.npz: array {key!r} is not numeric")
        if array.dtype.kind == "f" and not np.isfinite(array).all():
            raise CheckpointFormatError(f"parameters.npz: array {key!r} is not finite")


def check_tensor_like(name: str, stored: Any, target: Any) -> None:
    """``stored`` is a tensor of ``target``'s shape and dtype."""
    import torch

    if not isinstance(stored, torch.Tensor) or not isinstance(target, torch.Tensor):
        raise CheckpointFormatError(f"the checkpoint's {name} is not a tensor")
    if stored.shape != target.shape or stored.dtype != target.dtype:
        raise CheckpointFormatError(
            f"the checkpoint's {name} is {stored.dtype} {tuple(stored.shape)}, but this inner "
            f"loop's model needs {target.dtype} {tuple(target.shape)}"
        )


def check_state_dict(name: str, stored: Any, expected: Any, owner: Any) -> None:
    """Check a stored state dictionary against the rebuilt model's.

    A module's tensors by name and shape; an optimiser's groups, and each parameter's state
    (Adam's ``exp_avg`` and ``exp_avg_sq``, RMSprop's ``square_avg``, ...) of that parameter's
    shape.
    """
    import torch

    if not isinstance(stored, dict):
        raise CheckpointFormatError(f"the checkpoint's {name} is not a state dictionary")
    if not isinstance(owner, torch.optim.Optimizer):
        if set(stored) != set(expected):
            raise CheckpointFormatError(
                f"the checkpoint's {name} holds other tensors than the model's"
            )
        for key, tensor in stored.items():
            check_tensor_like(f"{name}.{key}", tensor, expected[key])
        return
    groups, state = stored.get("param_groups"), stored.get("state")
    own = owner.param_groups
    if (
        not isinstance(groups, list)
        or not isinstance(state, dict)
        or len(groups) != len(own)
        or not all(isinstance(group, dict) for group in groups)
    ):
        raise CheckpointFormatError(f"the checkpoint's {name} has other parameter groups")
    shapes: dict[Any, Any] = {}
    for group, mine in zip(groups, own, strict=True):
        indices = group.get("params")
        if not isinstance(indices, list) or len(indices) != len(mine["params"]):
            raise CheckpointFormatError(f"the checkpoint's {name} has other parameter groups")
        for index, parameter in zip(indices, mine["params"], strict=True):
            shapes[index] = parameter
        for key, value in group.items():
            if key != "params" and type(value) in (int, float):
                check_counter(f"{name} {key}", value)
    for index, entries in state.items():
        if index not in shapes or not isinstance(entries, dict):
            raise CheckpointFormatError(f"the checkpoint's {name} has state for no parameter")
        for key, value in entries.items():
            if not isinstance(value, torch.Tensor):
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise CheckpointFormatError(
                        f"the checkpoint's {name} state {key} is not a number"
                    )
                check_counter(f"{name} state {key}", value)
            elif not value.dtype.is_floating_point:
                raise CheckpointFormatError(f"the checkpoint's {name} state {key} is not a float")
            elif key == "step":
                if value.ndim != 0:
                    raise CheckpointFormatError(
                        f"the checkpoint's {name} state step is not one number"
                    )
                check_counter(f"{name} state step", float(value))
            elif value.shape != shapes[index].shape or value.dtype != shapes[index].dtype:
                raise CheckpointFormatError(
                    f"the checkpoint's {name} state {key} of parameter {index} has shape "
                    f"{tuple(value.shape)}, but the parameter has {tuple(shapes[index].shape)}"
                )


def check_counter(name: str, value: Any) -> None:
    """Check a counter: an integer in ``[0, MAX_COUNTER]`` or a finite float in that range.

    The fractions of :data:`FRACTION_COUNTERS` lie in ``[0, 1]``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CheckpointFormatError(f"the checkpoint's counter {name!r} is not a number")
    if isinstance(value, int):
        ok = 0 <= value <= MAX_COUNTER
    else:
        ok = math.isfinite(value) and 0.0 <= value <= float(MAX_COUNTER)
    if ok and name in FRACTION_COUNTERS:
        ok = 0.0 <= value <= 1.0
    if not ok:
        raise CheckpointFormatError(
            f"the checkpoint's counter {name!r} is {str(value)[:40]}, outside its range"
        )


def check_buffer_values(name: str, key: str, value: np.ndarray, buffer: Any) -> None:
    """Check the replay buffer's values against the spaces.

    They must be finite; flags 0 or 1; discrete observations and actions inside their spaces
    (they index embeddings and Q-values); continuous actions in [-1, 1] (SB3's off-policy
    learners store them scaled).
    """
    if value.dtype.kind not in "biuf":
        raise CheckpointFormatError(f"{name}: {key} is not numeric")
    if value.dtype.kind == "f" and not np.isfinite(value).all():
        raise CheckpointFormatError(f"{name}: {key} is not finite")
    if key in ("dones", "timeouts") and not np.isin(value, (0, 1)).all():
        raise CheckpointFormatError(f"{name}: {key} must hold 0 or 1")
    if key not in ("actions", "observations", "next_observations") or not value.size:
        return
    space = buffer.action_space if key == "actions" else buffer.observation_space
    if hasattr(space, "n") or hasattr(space, "nvec"):  # Discrete, MultiDiscrete, MultiBinary
        start = np.asarray(getattr(space, "start", 0))
        binary = type(space).__name__ == "MultiBinary"
        count = np.asarray(2 if binary else getattr(space, "n", getattr(space, "nvec", 2)))
        inside = (value == np.round(value)) & (value >= start) & (value < start + count)
    elif key == "actions" and hasattr(space, "low"):
        inside = np.abs(value) <= 1.0 + 1e-6
    else:
        return
    if not np.asarray(inside).all():
        raise CheckpointFormatError(
            f"{name}: {key} outside the {'action' if key == 'actions' else 'observation'} space"
        )
