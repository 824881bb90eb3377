"""Experiments: end-to-end runs and reproductions built on the library.

* :mod:`~apprenticeship.experiments.learn` and :mod:`~apprenticeship.experiments.learn_gym`:
  the ``learn`` runs (tabular task, Gymnasium environment) over the shared
  :mod:`~apprenticeship.experiments.runs` (their summary's headline numbers, the
  :class:`~apprenticeship.experiments.runs.LearnOutcome` both return, the checkpointed and
  resumable outer loop, a saved run's figures; ``learn`` adds a gridworld's heatmaps);
  :mod:`~apprenticeship.experiments.learn_gail`: GAIL's run, saved the same way.
* :mod:`~apprenticeship.experiments.compare`: every algorithm on the same tasks (settings,
  tasks, the learner registry, the runner and its summary).
* :mod:`~apprenticeship.experiments.reproductions`: the paper's gridworld and highway
  experiments over shared scaffolding (:mod:`~apprenticeship.experiments.reproductions.common`).
* :mod:`~apprenticeship.experiments.sweep`: the runner of independent cells (processes or Ray).
* :mod:`~apprenticeship.experiments.report` (intervals, CSV, Markdown) and
  :mod:`~apprenticeship.experiments.plots` (figures from plain tables): what they all report
  with.
"""
