"""Figures of a saved run (``apprenticeship plot DIR``). Needs the ``plots`` extra (matplotlib),
imported only when a figure is drawn."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from apprenticeship.algorithms.result import ApprenticeshipResult
from apprenticeship.feature_expectations import occupancy_measure
from apprenticeship.policies import TabularPolicy


def _pyplot() -> Any:
    try:
        import matplotlib
    except ImportError as error:
        raise ImportError("plots need matplotlib: pip install 'apprenticeship[plots]'") from error
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_run(directory: str | Path) -> list[Path]:
    """Write ``margins.png``, ``feature_expectations.png`` and, for gridworld runs,
    ``heatmaps.png`` into ``directory``; return their paths."""
    from apprenticeship.experiments.learn import TaskConfig, build_task

    folder = Path(directory)
    result = ApprenticeshipResult.load(folder)
    plt = _pyplot()
    scale = 1.0 - result.gamma if result.gamma is not None else 1.0
    label = "(1 - gamma) " if result.gamma is not None else ""
    paths = []

    figure, axis = plt.subplots(figsize=(6, 4))
    axis.semilogy(range(len(result.margins)), scale * np.asarray(result.margins), marker="o")
    axis.axhline(scale * result.eps, color="grey", linestyle="--", label="eps")
    axis.set_xlabel("iteration")
    axis.set_ylabel(f"{label}margin t")
    axis.set_title(f"{result.algorithm}: margin per iteration")
    axis.legend()
    paths.append(_save(figure, folder / "margins.png", plt))

    figure, axis = plt.subplots(figsize=(max(6, 0.15 * result.mu_expert.size), 4))
    index = np.arange(result.mu_expert.size)
    axis.bar(index - 0.2, scale * result.mu_expert, width=0.4, label="expert mu_E")
    axis.bar(
        index + 0.2, scale * result.mixture_feature_expectations, width=0.4, label="apprentice"
    )
    axis.set_xlabel("feature")
    axis.set_ylabel(f"{label}feature expectation")
    axis.legend()
    paths.append(_save(figure, folder / "feature_expectations.png", plt))

    task_file = folder / "task.json"
    if task_file.exists():
        config = TaskConfig(**json.loads(task_file.read_text())["config"])
        if config.environment == "gridworld":
            mdp, true_weights = build_task(config)
            with np.load(folder / "expert.npz", allow_pickle=False) as archive:
                expert = TabularPolicy(archive["expert_probabilities"])
            learned = result.weights[-1] if result.weights else np.zeros(mdp.n_features)
            panels = {
                "true reward": mdp.features @ true_weights,
                "learned reward w . phi (last w)": mdp.features @ learned,
                "expert occupancy (log10)": _log_occupancy(occupancy_measure(mdp, expert)),
                "apprentice occupancy, mixture (log10)": _log_occupancy(
                    occupancy_measure(mdp, result.mixture_policy())
                ),
            }
            figure, axes = plt.subplots(2, 2, figsize=(9, 8))
            for axis, (title, values) in zip(axes.ravel(), panels.items(), strict=True):
                image = axis.imshow(np.asarray(values).reshape(config.size, config.size))
                axis.set_title(title)
                axis.set_xticks([])
                axis.set_yticks([])
                figure.colorbar(image, ax=axis, fraction=0.046)
            paths.append(_save(figure, folder / "heatmaps.png", plt))
    return paths


def _log_occupancy(occupancy: np.ndarray) -> np.ndarray:
    """``log10`` of the occupancy, floored at 1e-6 of its peak so empty cells stay visible."""
    return np.log10(np.maximum(occupancy, 1e-6 * float(occupancy.max())))


def _save(figure: Any, path: Path, plt: Any) -> Path:
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path
