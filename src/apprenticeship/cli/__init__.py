"""The ``apprenticeship`` command line.

* ``apprenticeship learn``: an apprenticeship run on a tabular task (the main job), or with
  ``--env ENV_ID`` on a Gymnasium environment from recorded demonstrations (the deep extra).
* ``apprenticeship demo``: the tutorial's worked example, exactly (projection or max-margin).
* ``apprenticeship bounds``: the paper's iteration and sample bounds and the eps-horizon.
* ``apprenticeship plot DIR``: figures from a saved ``learn --out DIR`` run (matplotlib extra).
* ``apprenticeship gridworld``: plan an expert in the paper's gridworld, sample demonstrations
  and print its feature expectations three ways (exact, Monte Carlo, empirical).
* ``apprenticeship reproduce gridworld|highway``: the paper's experiments.
* ``apprenticeship compare``: every algorithm on the same tasks with the same metrics.

Layout: :mod:`~apprenticeship.cli.parser` assembles the parser and runs a command; each command
group adds its own sub-parsers and handlers (:mod:`~apprenticeship.cli.tabular`,
:mod:`~apprenticeship.cli.deep`, :mod:`~apprenticeship.cli.experiments`) over the shared options
and output of :mod:`~apprenticeship.cli.common`. The handlers parse, call the library and print.

Spellings: an ``eps`` flag is in units of ``mu`` (unscaled, as in the library); a
``(1 - gamma)``-scaled tolerance is spelled ``--scaled-eps``. Algorithm names are spelled with
hyphens (``max-margin``); the underscore spelling (``max_margin``) is accepted as well. Every
seed is ``--seed``, a non-negative integer.
"""

from __future__ import annotations

from apprenticeship.cli.parser import build_parser, main

__all__ = ["build_parser", "main"]
