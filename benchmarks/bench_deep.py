"""Deep apprenticeship learning on environments people know: one table, one figure, several seeds.

``python benchmarks/bench_deep.py [--tasks cartpole highway ...] [--seeds 0 1 2] [--quick]``

Every finished (task, method, demonstrations, seed) is stored in ``--out/TASK.json`` and skipped
when the command is run again, so a killed benchmark resumes where it stopped; different tasks
(or seeds) can run as separate processes (each write re-reads the file and adds its own entry).
``--report-only`` rebuilds ``table.md`` and ``figure.png`` from the stored runs. ``--quick`` is a
smoke run (one seed, 2 iterations of a 16th of the steps, 2 demonstrations) into ``--out/quick``.

Tasks (experts: the library's scripted ones, :data:`apprenticeship.envs.experts.SCRIPTED_EXPERTS`,
demonstrated with :func:`~apprenticeship.envs.rollouts.record_demonstrations`; demonstrations
of seed ``s`` are reset with seeds ``1000 s + i``, evaluations with ``10_000 + 100 s + i``):

* ``cartpole``: ``CartPole-v1``, expert ``cartpole-balance``, gamma 0.99, horizon 500, PPO.
  Features: 81 Gaussian RBFs (3 centres per dimension, normalised to unit length, each in
  (0, 1]) on the observation clipped to cart position [-2.4, 2.4], cart velocity [-2, 2], pole
  angle [-0.21, 0.21] rad, pole angular velocity [-2.5, 2.5].
* ``acrobot``: ``Acrobot-v1``, expert ``acrobot-energy``, gamma 0.99, horizon 500, PPO with
  observation/reward normalisation. Features (4, each in [0, 1]): 1 while the episode runs
  (so the discounted episode length is matched, and the true return -1 per step is linear in
  it); the tip height ``(-cos t1 - cos(t1 + t2) + 2) / 4`` from the cosines and sines of the
  two joint angles; ``|dt1| / 4 pi`` and ``|dt2| / 9 pi`` (the observation space's velocity
  bounds).
* ``mountaincar``: ``MountainCar-v0``, expert ``mountaincar-energy``, gamma 0.99, horizon 200,
  PPO with observation/reward normalisation. Features (3, in [0, 1]): 1 while the episode runs
  (the true return is -1 per step); the track height ``(sin(3 x) + 1) / 2`` of the position
  ``x`` in [-1.2, 0.6]; the speed ``|v| / 0.07``.
* ``pendulum``: ``Pendulum-v1``, expert ``pendulum-energy``, gamma 0.99, horizon 200, SAC
  (continuous torque). Features (2, in [0, 1]): ``theta^2 / pi^2`` with ``theta`` =
  ``atan2(sin, cos)`` in [-pi, pi] (0 upright) and ``dtheta^2 / 64`` (speed bound 8). The true
  reward ``-(theta^2 + 0.1 dtheta^2 + 0.001 u^2)`` is linear in them but for the torque term.
* ``highway``: ``apprenticeship/HighwayVector-v0`` (Box(0, 1, (7,))), the "nice" style's exact
  expert (:func:`apprenticeship.envs.highway.expert_policy`), the paper's 15 features
  (:class:`~apprenticeship.envs.highway.HighwayFeatures`: indicators of the lateral position
  and of the relative position of the car in the own lane, collision included, each 0 or
  ``1 / sqrt 2``), 200-step episodes, gamma 0.95, DQN with the replay buffer kept and
  relabelled for every ``w`` (:data:`HIGHWAY_DQN`); the true return is the style's reward.
  ``highway-long`` is the paper's setting: 1,200-step episodes (2 minutes at 10 Hz), gamma
  0.99, the same learner.
* ``mountaincar-noisy``, ``acrobot-noisy``, ``highway-noisy``: covariate shift at test time
  (:data:`NOISY`). The demonstrations come from the nominal task; every other environment
  (the apprentice's training, its Monte Carlo ``mu``, GAIL's, the references and the
  evaluation) executes a uniformly random action with probability 0.25
  (:class:`~apprenticeship.envs.perturbations.ExecutionNoise`) and, on MountainCar and
  Acrobot, starts from wider bounds (:class:`~apprenticeship.envs.perturbations.StartBounds`:
  the position in [-1.0, 0.0] against [-0.6, -0.4]; every state variable in [-0.5, 0.5]
  against [-0.1, 0.1]). Budgets, features and learners are the nominal tasks'. The expert's
  own ``mu`` under the perturbation is 5-12 away from the nominal ``mu_E``
  (``benchmarks/covariate_shift_gap.py``), so no margin closes there.

Learner settings are our own dicts (:data:`LEARNER_SETTINGS`) written from the rl-zoo3's
published tuned SB3 hyperparameters (``hyperparams/{ppo,dqn,sac}.yml`` of DLR-RM/rl-baselines3-zoo)
where it has them: CartPole PPO (8 envs, n_steps 32, batch 256, GAE 0.8, 20 epochs, lr 1e-3,
clip 0.2, no entropy bonus; the zoo's linear schedules are constants here because warm starts
continue one model across iterations), Acrobot PPO (normalised, n_steps 256, GAE 0.94, 4
epochs; 8 envs instead of 16), MountainCar PPO (normalised, 16 envs, n_steps 16, GAE 0.98, 4
epochs), Pendulum SAC (lr 1e-3, otherwise SB3's defaults, 1 env; a 20,000-transition buffer
that is kept across ``w``'s with its rewards recomputed for each new ``w``: the inner loop's
``relabel_replay_buffer``, :attr:`Task.inner_options`). The zoo's own gammas (0.98 for
CartPole PPO) are replaced by the task's gamma, which is also the discount of ``mu``. Budgets
(:data:`BUDGETS`): steps per outer iteration x iterations, sized for a 2-core machine.

Pendulum's budget, 4,000 x 3 = 12,000 SAC steps (the zoo trains SAC for 20,000), took 8-13
minutes per seed on one of two shared cores (SAC there: 10-40 steps/s with torch threads 1).
What it took (issue 12; seed 0 unless said): with 2,000 x 2 the responses were
worse than ``pi_0`` along ``w`` (returns -1339 and -1404 against the pretrained ``pi_0``'s
-1061), so the projection never moved (``t`` stayed 18.32, 0.03 of the expert). SAC alone, on
the true reward or on ``w . phi`` with the true reward's unit weights (rewards about 1/12 of
the true ones: no starvation, it learned faster), reaches the expert within 4,000-6,000 steps,
and the first ``w`` (``mu_E - mu_0``) is within 30 degrees of the true reward's weights. On
seed 0 with 4,000 x 3 and the buffer emptied for every ``w`` the mixture reached 0.95 only at
12,000 steps (0.04 at 8,000); keeping and relabelling the buffer reached it at 8,000 (seeds 1
and 2: at 4,000). A late, small ``w`` (the projection's residual) can be answered by a policy
with a poor return (-1489, -1574 on seeds 0 and 2) that serves ``mu_E``'s match: the mixture
gives it little weight, and the mixture stays at 0.96-0.99. The actor's pretraining (30
epochs: 120 Adam steps on 5 episodes) leaves ``pi_0`` about random (-1061); 200 epochs give
-269, and 20 episodes with 30 epochs -126 (the expert's level). That underfitted ``pi_0``
tilts the first ``w`` towards the speed (unit ``w`` (-0.48, -0.88) against the truth's
(-0.84, -0.54)), which slowed SAC: without pretraining (``projection warm``, seeds 0 and 1,
buffer relabelled) the mixture was at 0.98 after 4,000 steps on both (0.03 and 0.99 with it).
Pretraining for 200 epochs inside the benchmark (``--tasks pendulum --methods "projection warm
+ BC pretraining" --bc-epochs 200 --iterations 1``, seeds 0-2; stored in
``results/deep/diagnostics/pendulum-pretrain-200/``) did not bring ``pi_0`` closer, nor
did it repeat the -269 above: margins 44.4, 26.8, 18.3 (30 epochs: 18.3, 29.6, 35.5; random
actions about 37), ``pi_0``'s returns -1186, -692, -731, and after 4,000 SAC steps 37.2,
0.92, 7.85 against the cold run's final 0.22, 1.17, 0.47. The cold run is within 10% of its
final margin after its first 4,000 of 12,000 steps (seeds 0 and 1), so halving its steps
needs a warm start whose first response already beats cold's third: the warm-vs-cold target
is not met here.

The highway (issue 12), measured with ``benchmarks/diagnose_highway_responses.py``, which
computes every response's exact ``mu`` and return on the tabular model the environment samples
(seed 0, 5 demonstrations, unless said). Until then PPO (SB3 defaults, 12,000 x 4 steps,
pretrained or not) stopped at 0.68-0.69 of the expert (BC: 0.73 from 1 or 5 episodes, 0.98
from 20). What each lever showed:

* Where the time goes: the environment is not the bottleneck (5,300 steps/s alone, 3,500 with
  the reward wrapper); in one 6,000-step PPO iteration (23 s under cProfile) PPO's update took
  49%, rollouts 38% (of which the environments 19%, the policy's forward passes 15%) and the
  Monte Carlo ``mu`` 13%. The table's 58 steps/s (824-3,012 s for 48,000 steps) came from
  sharing the two cores with other runs (260 steps/s under cProfile at load 2.8).
* The ceiling of 4 iterations: with EXACT best responses and exact ``mu`` (the tabular inner
  loop, random ``pi_0``, ``mu_E`` from the same 5 episodes) projection's mixture is at 0.63,
  0.70, 0.78, 0.92 after 1-4 responses (seeds 1 and 2: 0.61, 0.70, 0.84, 0.84 and 0.62, 0.70,
  0.79, 0.85) and 0.95, 0.98, 0.92 after 30; with 20 episodes 0.98, 0.97, 0.97 after 30. So
  0.7 after 2-3 iterations is what projection itself gives; ``mu_E`` from 5 episodes limits
  the rest.
* PPO's responses did not respond: BC-pretrained, 6,000 steps per ``w``, its greedy policy
  was ``pi_0`` again (``w . mu`` -8.07 on the first ``w`` against ``pi_0``'s -8.07 and the
  exact optimum's +7.32; 8 iterations ended at a mixture of 0.68). The plateau is the inner
  loop's, not ``mu``'s noise.
* ``mu``'s noise: ``|mu_MC - mu_exact|`` was 0.2-0.65 (10 episodes) against margins of about
  1; the mixture weighted by the exact ``mu``'s hull differed by at most 0.02.
* DQN with the relabelled buffer (every transition of the run reused for every ``w``, as for
  Pendulum's SAC): each response within 0.0-0.4 of the exact optimum on its ``w`` (``w . mu``
  11.12 / 11.12, 3.34 / 3.74, 2.86 / 3.09, 3.87 / 3.91), the mixture at 0.63, 0.69, 0.74,
  0.98 after 1-4 responses of 6,000 steps. Here ``pi_0`` is random (DQN's pretraining, a
  later lever, is measured below).
* The result, 6,000 x 5 DQN steps (457-589 s per seed on one of two shared cores, load 3-3.5):
  mixture 0.98, 0.96, 0.89 on seeds 0-2 (best single policy 0.99, 0.99, 0.96; BC from the same
  5 episodes 0.73, 0.70, 0.72). Seed 2 is where ``mu_E`` from 5 episodes bounds projection:
  exact responses give 0.85 after 5 iterations and 0.92 after 30 there.
* ``highway-long``, the same learner and budget (573-1,003 s per seed; these runs are now in
  ``results/deep/budget-6000x5/``, the table's are 10 iterations long): mixture 0.92, 0.80,
  0.97 on seeds 0-2 (best 0.92, 0.93, 0.99), below BC from the same 5 episodes, which are
  1,200 steps long here (0.98, 0.99, 0.98; from 1 episode 0.71). Diagnosed on seed 0 (the
  same run, 4 iterations): every response within 0-10% of the exact optimum on its ``w`` (``w . mu``
  59.98 / 59.98, 25.08 / 28.01, 19.19 / 20.02, 32.09 / 32.62) and ``|mu_MC - mu_exact|``
  0.3-0.8 against margins of 2.5-5.5; exact responses reach 0.96 after 3 iterations (seed 0)
  and 0.98 after 5 (seed 1). So 5 iterations are too few for the ``w`` sequence the learner's
  near-optimal answers give.
* More, cheaper iterations at the same 30,000 steps, 3,000 x 10 (``--timesteps 3000
  --iterations 10``; runs in ``results/deep/budget-3000x10/``): not better, so the budgets stay
  6,000 x 5. ``highway-long``: mixture 0.93, 0.88, 0.94 on seeds 0-2 (6,000 x 5: 0.92, 0.80,
  0.97; best 0.95, 0.96, 0.95; 406-641 s per seed, load 2-3.5), still below BC's 0.98;
  ``highway``: 0.89, 0.92, 0.89 (6,000 x 5: 0.98, 0.96, 0.89; best 0.96, 0.95, 0.95; 298-359
  s, load 2). With 3,000 steps per ``w`` the later responses are weaker (returns of single
  policies down to -0.44 of the expert's level on ``highway-long``, margins 0.40-0.65 after 10
  iterations against 0.30-0.78 after 5 on ``highway``): the extra iterations buy ``w``'s, the
  halved steps lose answer quality: a wash on ``highway-long``, a loss on ``highway``.
* GAIL (PPO, SB3's defaults, 4 rounds per iteration) at the same 30,000 steps on ``highway``:
  0.73, 0.70, 0.72 on seeds 0-2 (115-131 s per seed), the same as BC from those 5 episodes
  (0.73, 0.70, 0.72): its own 5-episode estimate stops moving after 3,000-6,000 steps. On
  ``highway-long`` 0.71, 0.71, 0.72 (252-308 s), BC's level from 1 episode, below BC's 0.98
  from the same 5.
* The demonstrations in DQN's replay buffer (``projection warm + replayed demonstrations``:
  ``StableBaselinesSettings(replay_demonstrations=True)``, the 5 episodes' 6,000
  transitions there from the first step, relabelled with every ``w``; kept in
  ``results/deep/replayed-demonstrations/``): ``highway-long`` seed 0 ended at 0.83 (the
  same run without them: 0.92; the responses' returns 198, 131, 236, 203, 208 against 198,
  133, 234, 234, 129, margin 3.96 against 2.32; 775 s, load 4). No gain, so it is not a
  default; it stays a method and a ``learn`` flag (``--replay-demonstrations``).
* What 5 demonstrations allow (``benchmarks/demonstration_ceilings.py``,
  ``results/deep/diagnostics/ceilings_vector.json``): projection with EXACT best responses
  towards ``mu_E`` from the benchmark's own 5 episodes reaches 0.92, 0.86, 0.85 (seeds 0-2)
  after 5 responses on ``highway`` and 0.95, 0.98, 0.91 on ``highway-long``; towards ``mu_E``
  from 20 episodes 0.97, 0.93, 0.98 and 0.98, 0.99, 0.99 (after 10 responses on ``highway``:
  0.97, 0.97, 0.97). ``||mu_E - mu_true||`` falls from 0.48-0.81 to 0.20-0.34 on ``highway``.
  So ``projection warm`` also runs with 20 episodes on both highway tasks
  (:attr:`Task.warm_budgets`), with 10 responses on ``highway``; BC keeps its 1, 5 and
  20.
* What 20 episodes gave with the DQN learner (load 3-4, three runs beside each): ``highway``
  with 6,000 x 10 steps: 0.95, 0.94, 0.96 on seeds 0-2 (1,427, 1,061, 1,035 s; best single
  policies 0.98-1.00); with 6,000 x 5 (``results/deep/budget-6000x5-20demos/``)
  0.95, 0.93 on seeds 0-1 (5 episodes: 0.98, 0.96). The mixture's first 5 iterations repeat
  the 5-iteration run exactly, and the later 5 responses moved it by at most 0.01: their
  returns (0.37-0.93) fall below the best earlier one (0.98-1.00). ``highway-long`` with
  6,000 x 5: 0.88, 0.94, 0.86 (611-964 s; 5 episodes: 0.92, 0.80, 0.97), where the exact
  responses' ceiling is 0.98-0.99 (best single DQN responses 0.94-0.98): 5 iterations turned
  out to be the limit there (next item), not ``mu_E``.
* ``highway-long`` with 10 responses (6,000 x 10, :attr:`Task.warm_budgets`; the 5-response
  runs are kept in ``results/deep/budget-6000x5/``): from 5 episodes 0.97, 0.97, 0.97 on seeds
  0-2 (1,124-1,373 s per seed, load 3), against 0.92, 0.80, 0.97 after 5. The first 5
  iterations repeat the 5-response runs exactly; on seed 1 the 8th response (0.99 of the
  expert's return) took the margin from 4.34 to 1.86 and the mixture from 0.80 to 0.96. So
  the 5 iterations, not the DQN responses, were the limit: the exact responses' ceiling after
  10 is 0.95-0.98 (``ceilings_vector.json``). From 20 episodes: 0.97, 0.95, 0.97 (1,098-1,123 s;
  after 5: 0.88, 0.94, 0.86).
* DQN pretrained on the demonstrations (``projection warm + BC pretraining``; the Q-network
  fitted by DQfD's large-margin loss, :func:`~apprenticeship.envs.policies.
  action_margin_loss`, 30 epochs, 6,000 x 5 steps): on ``highway-long`` the cloned ``pi_0``
  is at 0.98 of the expert on all 3 seeds and the mixture ends at 0.97, 0.96, 0.96 (BC from
  the same 5 episodes 0.98, 0.99, 0.98; 570-733 s per seed). After ``pi_0`` the ``w``'s point
  along the residual ``mu_E - mu_0``, whose length (1.29-1.91) is 2.3-5.3 of its Monte Carlo
  standard errors; the responses to them score -0.71 to 0.39 of the expert and the hull
  keeps most of its weight on ``pi_0``. On ``highway``, where the cloned ``pi_0`` is at 0.70-0.73,
  the mixture ends at 0.68, 0.70, 0.82 (plain warm: 0.98, 0.96, 0.89): the responses to the
  residual ``w``'s (-0.74 to 0.88) leave the margin at 0.83-0.96, above cold's final 0.47
  and 0.58 on seeds 0-1 and below cold's 1.19 on seed 2 only at the last iteration. So
  pretraining DQN is a lever where cloning is already near the expert, not a default.
* ``highway-long`` cold (a new DQN for every ``w``, 6,000 x 5): 0.78, 0.76, 0.80 (311-518 s),
  final margins 4.36-4.75. The plain warm start reaches them after 0.80, 0.80, 1.00 of cold's
  steps; the DQN-pretrained one at ``pi_0`` (margins 1.29-1.91), so with no steps on all 3
  seeds: there the warm-vs-cold target is met. GAIL at the 10-iteration run's 60,000 steps
  (``--timesteps 6000 --iterations 10``; ``results/deep/gail-60000/``): 0.71, 0.71, 0.72
  (445-689 s), as at 30,000 (0.71 +- 0.01): it is at 0.71 after 6,000 steps and stays there.
* Why no warm start halves cold's steps on ``highway`` (and the plain one cannot on
  ``highway-long``): halving means cold's final margin after 2 of 5 iterations, and even
  EXACT best responses with exact ``mu`` (``demonstration_ceilings.py``, "margin after 2")
  leave projection at 1.09, 1.18, 1.36 on seeds 0-2 (cold DQN's final: 0.47, 0.58, 1.19) and
  at 5.21, 5.38, 5.35 on ``highway-long`` (cold's final: 4.36-4.75). Projection itself needs
  4-8 exact responses to get there on ``highway`` (seed 0: 1.12, 1.09, 1.03, 0.55 after 1-4).
  Only a ``pi_0`` already near ``mu_E`` skips those iterations: the DQN-pretrained start on
  ``highway-long`` (margins 1.29-1.91 at ``pi_0``), not on ``highway`` (1.74-2.14), where
  cloning 5 episodes reaches 0.70-0.73 of the expert.
* The noise stop (:func:`~apprenticeship.apprenticeship_learning`'s ``stop_within_noise``),
  replayed from the stored runs (:func:`noise_stop`: the runs are deterministic per call, so
  a run with the stop repeats their first iterations): see the table's last section.

* One demonstration of ``highway-long`` (``--demonstrations 1 --timesteps 6000 --iterations
  10``; 12-20 minutes per seed at load 5-6): projection over warm DQN from random actions ends
  at 0.94, 0.91, 0.92 (seeds 0-2), careful cloning of that one episode at 0.71, 0.71, 0.72 and
  GAIL at the same 60,000 steps at 0.71, 0.71, 0.72. Exact best responses towards the same
  one-episode ``mu_E`` reach 0.94, 0.95, 0.95 after 10 responses and 0.95 after 30 (that
  ``mu_E`` is 1.7-2.3 from the expert's exact ``mu``): the DQN responses are within 0.01-0.04
  of what the one demonstration allows.
* Careful cloning (``BC, standardised``) where the raw one was the only row: Pendulum 0.07 +-
  0.78 from 5 episodes (0.87 +- 0.20 from 20), the short highway 0.72 +- 0.04, CartPole 1.00:
  the raw and the careful fit agree except on MountainCar (0.00 against 0.98).
  ``benchmarks/beyond_cloning.py`` sets each regime's apprentice beside them.

The ceilings above come from ``apprenticeship_learning(mu_E, TabularInnerLoop(highway_mdp(
gamma=...)), algorithm="projection", eps=0.0, max_iterations=30)`` with each policy's
episode return computed exactly (:func:`diagnose_highway_responses.exact_return_and_mu`).

Methods (the apprenticeship ones run ``--iterations`` projection steps of the budget; ``mu``
of each response from ``--evaluation-episodes`` Monte Carlo episodes):

* ``projection warm`` / ``projection cold``: the inner loop continues one model across
  iterations, or trains a fresh one for each ``w``. Reported for the mixture (the guarantee's
  policy: ``sum_i lambda_i J(pi_i)`` with the hull weights of ``mu_E``) and the best policy.
* ``projection warm + BC pretraining``: the same warm loop whose policy is first fitted to
  the demonstrations (``StableBaselinesSettings(pretrain_epochs=...)``, ``--bc-epochs`` epochs:
  PPO's and SAC's actor by maximum likelihood, DQN's Q-network by DQfD's large-margin loss),
  so ``pi_0`` is the cloned policy and every ``w`` continues from it. No environment steps are
  spent on the fit.
* ``projection warm, adaptive mu`` / ``adaptive steps`` / ``all levers`` (only with
  ``--methods``): H5's other inner-loop levers (:data:`LEVER_OPTIONS`).
* ``projection warm, critic reset`` (only with ``--methods``): warm, with the critic
  re-initialised for every ``w``; the earlier version of this table measured it (it slowed
  CartPole down and did not help the highway).
* ``GAIL``: PPO with a discriminator reward at the same total number of environment steps
  (4 rounds per outer iteration).
* ``BC``: a policy network fitted to the demonstrations (no environment steps), for each of
  ``--bc-demonstrations`` (few, where cloning's compounding error shows, and many).

Reported, as mean +- the 95% Student-t half-width over seeds: the normalised return
``(J - J_random) / (J_expert - J_random)`` (1 = the expert, 0 = uniformly random actions; both
references measured on the same evaluation episodes); the final margin ``t`` and, beside it,
the mean over seeds of its own Monte Carlo 95% half-width ``1.96 se(t)`` (from the inner loop's
standard errors of ``mu``); the environment steps and wall seconds at the first iteration whose
mixture reaches 0.95 (over the seeds that reached it; GAIL's wall time is its total scaled by
the step fraction); and per seed the fraction of cold's steps after which the warm run's margin
was at or below cold's final margin (the target: <= 1/2).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

import apprenticeship as ap
from apprenticeship.envs.task_features import (  # the features of the tasks below
    acrobot_features,
    mountaincar_features,
    pendulum_features,
)
from apprenticeship.inner_loops.sb3_settings import StableBaselinesSettings

#: The normalised return a method must reach to count as expert-level.
EXPERT_LEVEL = 0.95


@dataclass(frozen=True)
class Budget:
    """Environment steps per outer iteration and the number of iterations (and its total)."""

    timesteps: int
    iterations: int

    def __post_init__(self) -> None:
        if self.timesteps < 1 or self.iterations < 1:
            raise ValueError(f"a budget needs positive steps and iterations, got {self}")

    @property
    def total(self) -> int:
        """The environment steps of the whole run: ``timesteps * iterations``."""
        return self.timesteps * self.iterations

    def quick(self) -> Budget:
        """A budget for quick runs: a sixteenth of the steps (at least 256), two iterations."""
        return Budget(max(self.timesteps // 16, 256), 2)


@dataclass(frozen=True)
class Task:
    """One benchmark task: the environment, its expert, features, discount and learner."""

    name: str
    env_id: str
    features: ap.FeatureMap
    expert: Callable[[Any], Any]
    gamma: float
    horizon: int
    budget: Budget
    learner: str = "ppo"
    n_envs: int = 4
    normalize: bool = False
    learner_kwargs: dict[str, Any] = field(default_factory=dict)
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    #: Settings of the inner loop for this task (fields of
    #: :class:`~apprenticeship.inner_loops.sb3_settings.StableBaselinesSettings`).
    inner_options: dict[str, Any] = field(default_factory=dict)
    #: ``projection warm``'s budget per number of demonstrations where it is not the task's
    #: :attr:`budget`; counts not among ``--demonstrations`` run too: the highway tasks' 20
    #: episodes, where ``mu_E`` from 5 caps even exact best responses
    #: (``benchmarks/demonstration_ceilings.py``), and 10 responses where 5 were too few.
    warm_budgets: dict[int, Budget] = field(default_factory=dict)
    #: The covariate-shift regime: the chance per step that a random action replaces the
    #: agent's (:class:`~apprenticeship.envs.perturbations.ExecutionNoise`) and the start
    #: bounds (:class:`~apprenticeship.envs.perturbations.StartBounds`) of every environment
    #: but the demonstrations' (:meth:`make` with ``nominal``).
    execution_noise: float = 0.0
    start_bounds: tuple[float, float] | None = None

    def make(self, nominal: bool = False) -> Any:
        """The task's environment, perturbed unless ``nominal``.

        Training, ``mu`` and evaluation use the perturbed one; the demonstrations the
        nominal one.
        """
        import gymnasium as gym

        import apprenticeship.envs  # noqa: F401 - registers the highway
        from apprenticeship.envs.perturbations import ExecutionNoise, StartBounds

        env = gym.make(self.env_id, max_episode_steps=self.horizon, **self.env_kwargs)
        if nominal:
            return env
        if self.start_bounds is not None:
            env = StartBounds(env, *self.start_bounds)
        if self.execution_noise > 0:
            env = ExecutionNoise(env, self.execution_noise)
        return env


#: Our DQN settings for the highway (not from the zoo, which has no such task): one gradient
#: step of a 128-transition batch per environment step, a buffer that holds every transition of
#: the run, the target network copied every 500 steps, exploration from 1 to 0.05 over the first
#: 30% of each ``w``'s steps.
HIGHWAY_DQN: dict[str, Any] = {
    "learning_rate": 1e-3,
    "buffer_size": 100_000,
    "learning_starts": 1_000,
    "batch_size": 128,
    "target_update_interval": 500,
    "exploration_fraction": 0.3,
    "exploration_final_eps": 0.05,
    "train_freq": 1,
    "gradient_steps": 1,
    "policy_kwargs": {"net_arch": [256, 256]},
}

#: Our learner settings per task (from rl-zoo3's tuned values where it has them; see above).
LEARNER_SETTINGS: dict[str, dict[str, Any]] = {
    "cartpole": {
        "learner": "ppo",
        "n_envs": 8,
        "learner_kwargs": {
            "n_steps": 32,
            "batch_size": 256,
            "gae_lambda": 0.8,
            "n_epochs": 20,
            "ent_coef": 0.0,
            "learning_rate": 1e-3,
            "clip_range": 0.2,
        },
    },
    "acrobot": {
        "learner": "ppo",
        "n_envs": 8,
        "normalize": True,
        "learner_kwargs": {"n_steps": 256, "gae_lambda": 0.94, "n_epochs": 4, "ent_coef": 0.0},
    },
    "mountaincar": {
        "learner": "ppo",
        "n_envs": 16,
        "normalize": True,
        "learner_kwargs": {"n_steps": 16, "gae_lambda": 0.98, "n_epochs": 4, "ent_coef": 0.0},
    },
    "pendulum": {
        "learner": "sac",
        "n_envs": 1,
        "learner_kwargs": {"learning_rate": 1e-3, "buffer_size": 20_000},
        # keep the buffer across w's, its rewards recomputed for each new w
        "inner_options": {"relabel_replay_buffer": True},
    },
    # DQN (issue 12): PPO's responses hardly moved from pi_0 (see the module docstring); DQN
    # with the replay buffer kept and relabelled for every w answers each w near-optimally.
    "highway": {
        "learner": "dqn",
        "n_envs": 1,
        "learner_kwargs": HIGHWAY_DQN,
        "inner_options": {"relabel_replay_buffer": True},
    },
}

#: Steps per outer iteration x iterations, per task.
BUDGETS: dict[str, Budget] = {
    "cartpole": Budget(12_288, 4),
    "acrobot": Budget(16_384, 3),
    "mountaincar": Budget(16_384, 3),
    "pendulum": Budget(4_000, 3),
    "highway": Budget(6_000, 5),
    "highway-long": Budget(6_000, 5),
}

TASK_NAMES = (
    "cartpole",
    "highway",
    "acrobot",
    "mountaincar",
    "pendulum",
    "highway-long",
    "mountaincar-noisy",
    "acrobot-noisy",
    "highway-noisy",
)

#: The covariate-shift regime's perturbations per task: (random-action probability, start
#: bounds or None); the demonstrations stay nominal.
NOISY: dict[str, tuple[float, tuple[float, float] | None]] = {
    "mountaincar": (0.25, (-1.0, 0.0)),
    "acrobot": (0.25, (-0.5, 0.5)),
    "highway": (0.25, None),
}


def make_tasks() -> dict[str, Task]:
    """Every benchmark task by name (the module docstring documents each)."""
    from apprenticeship.envs.experts import scripted_expert
    from apprenticeship.envs.highway import HighwayFeatures, expert_policy
    from apprenticeship.experiments.reproductions.highway import STYLES

    def settings(name: str) -> dict[str, Any]:
        return {**LEARNER_SETTINGS[name], "budget": BUDGETS[name]}

    highway = Task(
        name="highway",
        env_id="apprenticeship/HighwayVector-v0",
        env_kwargs={"reward_weights": STYLES["nice"]},
        features=HighwayFeatures(),
        expert=expert_policy(STYLES["nice"]),
        gamma=0.95,
        horizon=200,
        warm_budgets={20: Budget(6_000, 10)},
        **settings("highway"),
    )
    tasks = [
        Task(
            name="cartpole",
            env_id="CartPole-v1",
            features=ap.RadialBasisFeatures(
                low=[-2.4, -2.0, -0.21, -2.5], high=[2.4, 2.0, 0.21, 2.5], centers_per_dimension=3
            ),
            expert=scripted_expert("cartpole-balance"),
            gamma=0.99,
            horizon=500,
            **settings("cartpole"),
        ),
        highway,
        Task(
            name="acrobot",
            env_id="Acrobot-v1",
            features=ap.CallableFeatures(acrobot_features, 4),
            expert=scripted_expert("acrobot-energy"),
            gamma=0.99,
            horizon=500,
            **settings("acrobot"),
        ),
        Task(
            name="mountaincar",
            env_id="MountainCar-v0",
            features=ap.CallableFeatures(mountaincar_features, 3),
            expert=scripted_expert("mountaincar-energy"),
            gamma=0.99,
            horizon=200,
            **settings("mountaincar"),
        ),
        Task(
            name="pendulum",
            env_id="Pendulum-v1",
            features=ap.CallableFeatures(pendulum_features, 2),
            expert=scripted_expert("pendulum-energy"),
            gamma=0.99,
            horizon=200,
            **settings("pendulum"),
        ),
        replace(
            highway,
            name="highway-long",
            gamma=0.99,
            horizon=1200,
            budget=BUDGETS["highway-long"],
            warm_budgets={5: Budget(6_000, 10), 20: Budget(6_000, 10)},
        ),
    ]
    by_name = {task.name: task for task in tasks}
    for name, (probability, bounds) in NOISY.items():
        noisy = replace(
            by_name[name], name=f"{name}-noisy", execution_noise=probability, start_bounds=bounds
        )
        by_name[noisy.name] = noisy
    return by_name


def normalised_return(value: float, expert: float, random: float) -> float:
    """``(J - J_random) / (J_expert - J_random)``: 1 for the expert, 0 for random actions."""
    if not expert > random:
        raise ValueError(f"the expert's return {expert} must exceed the random one {random}")
    return (value - random) / (expert - random)


def episode_returns(task: Task, policy: Callable[[Any], Any], episodes: int, seed: int) -> float:
    """Mean undiscounted environment return of ``policy(observation)`` over ``episodes`` episodes.

    The episodes are reset with seeds ``seed, seed + 1, ...``.
    """
    from apprenticeship.envs.rollouts import record_demonstrations

    env = task.make()
    try:
        demos = record_demonstrations(env, policy, episodes, seed=seed)
    finally:
        env.close()
    assert demos.rewards is not None
    return float(demos.rewards.sum() / len(demos))


def batch_returns(
    task: Task, policy: Callable[[np.ndarray], Any], episodes: int, seed: int
) -> float:
    """:func:`episode_returns` of a batch policy (``observations -> actions``)."""
    return episode_returns(task, lambda o: policy(np.asarray(o)[None])[0], episodes, seed)


@dataclass(frozen=True)
class Settings:
    """What a run depends on besides its task, method and seed."""

    budget: Budget
    evaluation_episodes: int
    return_episodes: int
    bc_epochs: int

    @staticmethod
    def evaluation_seed(seed: int) -> int:
        """The first reset seed of the evaluation episodes of run ``seed``."""
        return 10_000 + 100 * seed


def demonstrations(task: Task, count: int, seed: int) -> ap.Demonstrations:
    """``count`` expert episodes for ``seed`` (episode ``i`` reset with ``1000 seed + i``)."""
    from apprenticeship.envs.rollouts import record_demonstrations

    env = task.make(nominal=True)
    try:
        return record_demonstrations(env, task.expert, count, seed=1000 * seed)
    finally:
        env.close()


def reference_returns(task: Task, settings: Settings, seed: int) -> dict[str, float]:
    """The expert's and uniformly random actions' returns on the evaluation episodes."""
    from apprenticeship.envs.policies import RandomPolicy

    env = task.make()
    random_policy = RandomPolicy(env.action_space, seed)
    env.close()
    episodes, start = settings.return_episodes, settings.evaluation_seed(seed)
    return {
        "expert_return": episode_returns(task, task.expert, episodes, start),
        "random_return": batch_returns(task, random_policy, episodes, start),
    }


def learn_by_projection(
    mu_expert: np.ndarray, inner: Any, iterations: int, seed: int
) -> tuple[ap.ApprenticeshipResult, float]:
    """Projection (``eps = 0``) for ``iterations`` outer steps over ``inner``.

    Returns the :class:`~apprenticeship.ApprenticeshipResult` and its wall seconds.
    """
    start = time.perf_counter()
    result = ap.apprenticeship_learning(
        mu_expert, inner, algorithm="projection", eps=0.0, max_iterations=iterations, seed=seed
    )
    return result, time.perf_counter() - start


def inner_settings(task: Task, timesteps: int, **options: Any) -> StableBaselinesSettings:
    """The inner loop's settings for ``task`` at ``timesteps`` environment steps per iteration.

    The task's learner, environments, normalisation, horizon, learner keywords and
    :attr:`Task.inner_options`; ``options`` (``warm_start``, ``reset_critic``, ...) add to them
    or replace them.
    """
    return StableBaselinesSettings(
        **{
            "learner": task.learner,
            "n_envs": task.n_envs,
            "timesteps": timesteps,
            "normalize": task.normalize,
            "horizon": task.horizon,
            "learner_kwargs": task.learner_kwargs,
            **task.inner_options,
            **options,
        }
    )


def run_projection(
    task: Task, demos: ap.Demonstrations, settings: Settings, seed: int, **options: Any
) -> dict[str, Any]:
    """Projection over the SB3 inner loop.

    ``options`` are inner-loop settings (``warm_start``, ``reset_critic``, ...); the inner loop
    gets the demonstrations, for ``pretrain_epochs`` and ``replay_demonstrations``.
    """
    from apprenticeship.inner_loops.sb3 import StableBaselinesInnerLoop

    mu_expert = ap.empirical_feature_expectations(demos, task.features, task.gamma)
    expert_error = expert_feature_standard_error(demos, task)
    inner = StableBaselinesInnerLoop(
        task.make,
        task.features,
        inner_settings(
            task,
            settings.budget.timesteps,
            evaluation_episodes=settings.evaluation_episodes,
            **options,
        ),
        gamma=task.gamma,
        seed=seed,
        demonstrations=demos,
    )
    result, seconds = learn_by_projection(mu_expert, inner, settings.budget.iterations, seed)
    evaluation = settings.evaluation_seed(seed)
    returns = [
        batch_returns(task, policy, settings.return_episodes, evaluation)
        for policy in result.policies
    ]
    steps = np.cumsum([0.0] + [r.statistics["environment_steps"] for r in result.history[1:]])
    mixture_returns = []
    for i in range(len(result.history)):
        hull = ap.nearest_point_in_hull(mu_expert, result.feature_expectations[: i + 1])
        mixture_returns.append(float(hull.weights @ np.asarray(returns[: i + 1])))
    return {
        "margins": [float(m) for m in result.margins],
        "environment_steps": [float(s) for s in steps],
        "wall_seconds": [float(r.wall_seconds) for r in result.history],
        "returns": returns,
        "mixture_returns": mixture_returns,
        # the Monte Carlo standard error of each t_i from the learner's mu (None where not
        # known; mu_E's own error is not included: expert_standard_error is not passed)
        "margin_standard_errors": list(result.margin_standard_errors),
        "mu_episodes": [r.statistics.get("mu_episodes") for r in result.history],
        # every policy's Monte Carlo mu with its per-feature standard error, and mu_E: what a
        # different mixture over the same policies would give can be computed from the store
        "feature_expectations": np.asarray(result.feature_expectations).tolist(),
        "feature_expectation_standard_errors": [
            None if r.feature_standard_error is None else r.feature_standard_error.tolist()
            for r in result.history
        ],
        "expert_feature_expectations": np.asarray(mu_expert).tolist(),
        "expert_feature_standard_errors": (
            None if expert_error is None else np.asarray(expert_error).tolist()
        ),
        "seconds": seconds,
    }


def run_gail(task: Task, demos: ap.Demonstrations, settings: Settings, seed: int) -> dict[str, Any]:
    """GAIL on ``task`` from ``demos`` with the run's budget: its returns and steps."""
    from apprenticeship.baselines.gail import gail
    from apprenticeship.envs.policies import FrozenPolicy, frozen_network_copy

    rounds = 4 * settings.budget.iterations
    start = time.perf_counter()
    trained = gail(
        task.make,
        demos,
        rounds=rounds,
        steps=max(settings.budget.timesteps // 4, task.n_envs * 8),
        n_envs=task.n_envs,
        gamma=task.gamma,
        seed=seed,
        ppo_kwargs=task.learner_kwargs if task.learner == "ppo" else None,
    )
    seconds = time.perf_counter() - start
    final = FrozenPolicy(frozen_network_copy(trained.model.policy))
    log = trained.log
    return {
        "environment_steps": [float(s) for s in log.environment_steps],
        # per round: GAIL's own 5-episode estimate; the final return is re-measured below
        "returns": [float(r) for r in log.learner_return],
        "final_return": batch_returns(
            task, final, settings.return_episodes, settings.evaluation_seed(seed)
        ),
        "discriminator_accuracy": [float(a) for a in log.discriminator_accuracy],
        "seconds": seconds,
    }


def run_bc(
    task: Task, demos: ap.Demonstrations, settings: Settings, seed: int, *, careful: bool = False
) -> dict[str, Any]:
    """Behavioural cloning from ``demos``, carefully tuned or as stored.

    With ``careful``, as a careful user would run it (standardised observations, the epochs, at
    most ``settings.bc_epochs``, chosen on held-out demonstrations); otherwise raw observations
    for ``settings.bc_epochs`` epochs (the stored ``BC`` rows).
    """
    from apprenticeship.baselines.cloning import behavioral_cloning_network

    env = task.make()
    start = time.perf_counter()
    policy = behavioral_cloning_network(
        demos,
        env.observation_space,
        env.action_space,
        epochs=settings.bc_epochs,
        standardize=careful,
        validation_fraction=0.2 if careful and len(demos) > 1 else None,
        seed=seed,
    ).policy
    env.close()
    seconds = time.perf_counter() - start
    returns = batch_returns(task, policy, settings.return_episodes, settings.evaluation_seed(seed))
    return {"final_return": returns, "seconds": seconds}


#: Method name -> how it runs on (task, demonstrations, settings, seed).
METHODS: dict[str, Callable[[Task, ap.Demonstrations, Settings, int], dict[str, Any]]] = {
    "projection warm": lambda t, d, s, seed: run_projection(t, d, s, seed, warm_start=True),
    "projection warm + BC pretraining": lambda t, d, s, seed: run_projection(
        t, d, s, seed, warm_start=True, **LEVER_OPTIONS["BC pretraining"](d, s)
    ),
    "projection cold": lambda t, d, s, seed: run_projection(t, d, s, seed, warm_start=False),
    "BC": run_bc,
    "BC, standardised": lambda t, d, s, seed: run_bc(t, d, s, seed, careful=True),
    "GAIL": run_gail,
    "projection warm, critic reset": lambda t, d, s, seed: run_projection(
        t, d, s, seed, warm_start=True, reset_critic=True
    ),
}
#: H5's other inner-loop levers (issue 12), available with ``--methods``: as many Monte Carlo
#: episodes as a standard error of 0.05 on ``w . mu`` needs (at most 100), and a step budget
#: that goes on in thirds of an iteration while the reward under ``w`` climbs (at most 3x).
LEVER_OPTIONS: dict[str, Callable[[ap.Demonstrations, Settings], dict[str, Any]]] = {
    "adaptive mu": lambda d, s: {"max_evaluation_episodes": 100, "mu_standard_error_target": 0.05},
    "adaptive steps": lambda d, s: {
        "max_timesteps": 3 * s.budget.timesteps,
        "check_every": max(s.budget.timesteps // 3, 1),
    },
    "BC pretraining": lambda d, s: {"pretrain_epochs": s.bc_epochs},
}


def all_levers(task: Task, d: ap.Demonstrations, s: Settings, seed: int) -> dict[str, Any]:
    """Projection over the SB3 inner loop with every lever of :data:`LEVER_OPTIONS` on."""
    options: dict[str, Any] = {}
    for lever in LEVER_OPTIONS.values():
        options.update(lever(d, s))
    return run_projection(task, d, s, seed, warm_start=True, **options)


METHODS["projection warm, adaptive mu"] = lambda t, d, s, seed: run_projection(
    t, d, s, seed, warm_start=True, **LEVER_OPTIONS["adaptive mu"](d, s)
)
METHODS["projection warm, adaptive steps"] = lambda t, d, s, seed: run_projection(
    t, d, s, seed, warm_start=True, **LEVER_OPTIONS["adaptive steps"](d, s)
)
METHODS["projection warm, all levers"] = all_levers
#: The off-policy learners' warm start from the demonstrations: their transitions in every
#: replay buffer, relabelled with each ``w`` (``StableBaselinesSettings(replay_demonstrations=)``).
METHODS["projection warm + replayed demonstrations"] = lambda t, d, s, seed: run_projection(
    t, d, s, seed, warm_start=True, replay_demonstrations=True
)

#: What runs by default (the critic reset was measured by the previous version of this table:
#: it slowed CartPole down and did not help the highway; ``--methods`` can still ask for it).
DEFAULT_METHODS = (
    "projection warm",
    "projection warm + BC pretraining",
    "projection cold",
    "BC",
    "BC, standardised",
    "GAIL",
)

#: The methods that clone the demonstrations (no environment steps, no budget).
CLONING_METHODS = ("BC", "BC, standardised")


def applies(method: str, task: Task) -> bool:
    """Whether ``method`` runs on ``task``.

    Replayed demonstrations need a replay buffer, which PPO lacks.
    """
    return "replayed demonstrations" not in method or task.learner != "ppo"


def run_key(method: str, n_demonstrations: int, seed: int) -> str:
    """The store's key of one run."""
    return f"{method} | {n_demonstrations} demos | seed {seed}"


def parse_key(key: str) -> tuple[str, int, int]:
    """``(method, demonstrations, seed)`` of a store key (:func:`run_key`'s inverse)."""
    method, demos, seed = key.split(" | ")
    return method, int(demos.split()[0]), int(seed.split()[1])


# --- summaries -----------------------------------------------------------------------------


def first_reaching(values: Sequence[float], threshold: float, at_most: bool = False) -> int | None:
    """The first index whose value is >= ``threshold`` (<= with ``at_most``), else None."""
    for index, value in enumerate(values):
        if (value <= threshold) if at_most else (value >= threshold):
            return index
    return None


def warm_fraction_of_cold(
    warm: dict[str, Any], cold: dict[str, Any], pretrained: bool = False
) -> float | None:
    """Steps after which warm's margin first was <= cold's final margin, over cold's steps.

    Only trained responses count (iteration 0 is the same random policy in both runs), unless
    ``pretrained``: then ``pi_0`` is the policy fitted to the demonstrations, and reaching the
    margin with it takes no environment steps.
    """
    start = 0 if pretrained else 1
    index = first_reaching(warm["margins"][start:], cold["margins"][-1], at_most=True)
    if index is None:
        return None
    return warm["environment_steps"][index + start] / cold["environment_steps"][-1]


def curve(run: dict[str, Any]) -> list[float]:
    """The run's return curve: the mixture's for apprenticeship runs, else per round."""
    return list(run.get("mixture_returns", run.get("returns", [run.get("final_return")])))


def summarise(task_store: dict[str, Any]) -> list[dict[str, Any]]:
    """Per (method, demonstrations) over seeds: normalised returns, margins, steps to 0.95."""
    from apprenticeship.experiments.report import confidence_interval

    references = task_store.get("reference", {})
    groups: dict[tuple[str, int, tuple[int, ...]], list[tuple[int, dict[str, Any]]]] = {}
    for key, run in task_store.get("runs", {}).items():
        method, demos, seed = parse_key(key)
        budget = () if method in CLONING_METHODS else tuple(run.get("budget", ()))
        if str(seed) in references:
            groups.setdefault((method, demos, budget), []).append((seed, run))
    rows = []
    for (method, demos, budget), runs in sorted(groups.items(), key=lambda item: _order(item[0])):
        final, best, margins, steps, seconds, reached = [], [], [], [], [], 0
        half_widths, initial, gains = [], [], []
        for seed, run in runs:
            reference = references[str(seed)]

            def norm(value: float, reference: dict[str, float] = reference) -> float:
                return normalised_return(
                    value, reference["expert_return"], reference["random_return"]
                )

            values = curve(run)
            final.append(norm(run["final_return"] if "final_return" in run else values[-1]))
            if "mixture_returns" in run:
                # pi_0 is iteration 0 (random actions, or the clone when pretrained): what the
                # iterations add is the final mixture's return over it
                initial.append(norm(values[0]))
                gains.append(final[-1] - initial[-1])
                best.append(norm(max(run["returns"])))
                margins.append(run["margins"][-1])
                error = run.get("margin_standard_errors", [None])[-1]
                if error is not None:
                    half_widths.append(1.96 * error)
            if "environment_steps" in run:
                normalised = [norm(v) if math.isfinite(v) else -math.inf for v in values]
                # only the iterations after pi_0 count: a cloned pi_0 at the expert's level is
                # cloning's result, not the apprentice's
                after = first_reaching(normalised[1:], EXPERT_LEVEL)
                index = None if after is None else after + 1
                if index is not None:
                    reached += 1
                    steps.append(run["environment_steps"][index])
                    if "wall_seconds" in run:
                        seconds.append(run["wall_seconds"][index])
                    else:
                        fraction = run["environment_steps"][index] / run["environment_steps"][-1]
                        seconds.append(fraction * run["seconds"])
        rows.append(
            {
                "method": method,
                "demonstrations": demos,
                "budget": budget,
                "seeds": len(runs),
                "final": confidence_interval(final),
                "best": confidence_interval(best) if best else None,
                "initial": confidence_interval(initial) if initial else None,
                "gain": confidence_interval(gains) if gains else None,
                "margin": confidence_interval(margins) if margins else None,
                "margin_half_width": float(np.mean(half_widths)) if half_widths else None,
                "total_steps": max(r.get("environment_steps", [0.0])[-1] for _, r in runs),
                "seconds": confidence_interval([r["seconds"] for _, r in runs]),
                "reached": reached,
                "steps_to_level": confidence_interval(steps) if steps else None,
                "seconds_to_level": confidence_interval(seconds) if seconds else None,
            }
        )
    return rows


def _order(group: tuple[Any, ...]) -> tuple[Any, ...]:
    names = list(METHODS)
    method, *rest = group
    return (names.index(method) if method in names else len(names), *rest)


#: The warm starts compared with ``projection cold``: the continued model, and the continued
#: model whose ``pi_0`` is the actor fitted to the demonstrations (no environment steps).
WARM_STARTS = ("projection warm", "projection warm + BC pretraining")


def warm_vs_cold(
    task_store: dict[str, Any], method: str = "projection warm"
) -> list[tuple[int, int, float | None]]:
    """Each seed's ``method`` steps as a fraction of cold's, where the seed has both runs.

    Tuples of (seed, demonstrations, fraction).
    """
    runs = task_store.get("runs", {})
    pairs = []
    for key, warm in runs.items():
        name, demos, seed = parse_key(key)
        cold = runs.get(run_key("projection cold", demos, seed))
        if name == method and cold is not None:
            pretrained = "pretraining" in method
            pairs.append((seed, demos, warm_fraction_of_cold(warm, cold, pretrained)))
    return sorted(pairs)


#: The z of the noise stop replayed from the stored runs (``stop_within_noise``).
NOISE_STOP_Z = 1.96


def noise_stop(run: dict[str, Any], z: float = NOISE_STOP_Z) -> int | None:
    """The iteration at which ``stop_within_noise=z`` would have stopped this run.

    For ``apprenticeship_learning(..., stop_within_noise=z)`` with ``eps`` 0: the first
    iteration whose margin ``t <= z se(t)`` (the stored Monte Carlo standard error); ``None`` if
    none. The responses are a deterministic function of the call index, so a run with the stop
    repeats this run's first iterations exactly.
    """
    from apprenticeship.algorithms.stopping import margin_within_noise

    errors = run.get("margin_standard_errors") or []
    for index, (margin, error) in enumerate(zip(run["margins"], errors, strict=False)):
        if margin_within_noise(margin, error, 0.0, z):
            return index
    return None


def expert_feature_standard_error(demos: ap.Demonstrations, task: Task) -> np.ndarray | None:
    """The standard error of each feature of ``mu_E`` estimated from ``demos``.

    The per-episode discounted sums' standard deviation over ``sqrt(m)``; ``None`` for one
    episode.
    """
    if len(demos) < 2:
        return None
    sums = ap.discounted_feature_sums(demos, task.features, task.gamma)
    return ap.MonteCarloEstimate.from_episode_sums(sums, 0, 0.0).standard_error


def replayed_mixture(
    run: dict[str, Any],
    stop_z: float | None = None,
    keep_z: float | None = None,
    expert_error: np.ndarray | None = None,
) -> tuple[int, float]:
    """(last iteration, mixture return) of this run replayed with other stop and keep rules.

    The rules are ``stop_within_noise=stop_z`` and ``keep_initial_within_noise=keep_z``: the
    responses are those of the stored run (a stopped run repeats its first iterations), the
    mixture the hull weights of the stored ``mu``'s, put on ``pi_0`` where they do not beat it
    beyond ``keep_z`` standard errors of ``t_0``
    (:func:`apprenticeship.algorithms.mixing.mixture_or_initial_policy`). Runs stored without
    their ``mu``'s compare projection's ``t_last`` (>= the mixture's distance) instead. With
    ``expert_error`` (``mu_E``'s per-feature standard error), ``t_0``'s standard error counts
    ``mu_E``'s noise too (the stored one is ``mu_0``'s alone), where the run stored ``mu_0``'s
    per-feature errors.
    """
    from apprenticeship.algorithms.mixing import mixture_or_initial_policy
    from apprenticeship.algorithms.stopping import margin_standard_error

    last = len(run["margins"]) - 1
    if stop_z is not None:
        stopped = noise_stop(run, stop_z)
        last = last if stopped is None else stopped
    error = (run.get("margin_standard_errors") or [None])[0]
    if "feature_expectations" not in run:
        # older runs stored no mu's: the stored mixture, and projection's own t_last (the
        # distance of a point of the hull, so >= the mixture's) in place of its distance
        value = float(run["mixture_returns"][last])
        beats = keep_z is None or error is None
        if not beats:
            beats = run["margins"][0] - run["margins"][last] > keep_z * error
        return last, value if beats else float(run["returns"][0])
    mus = np.asarray(run["feature_expectations"][: last + 1], dtype=float)
    mu_expert = np.asarray(run["expert_feature_expectations"], dtype=float)
    initial_errors = (run.get("feature_expectation_standard_errors") or [None])[0]
    if expert_error is not None and initial_errors is not None:
        error = margin_standard_error(
            mu_expert,
            mus[:1],
            np.ones(1),
            float(np.linalg.norm(mu_expert - mus[0])),
            np.asarray(expert_error, dtype=float),
            [np.asarray(initial_errors, dtype=float)],
        )
    weights = ap.nearest_point_in_hull(mu_expert, mus).weights
    if keep_z is not None:
        weights = mixture_or_initial_policy(weights, mu_expert, mus, error, keep_z)
    return last, float(weights @ np.asarray(run["returns"][: last + 1], dtype=float))


#: The replayed variants of the outer loop: (label, stop_within_noise,
#: keep_initial_within_noise, whether ``t_0``'s standard error counts ``mu_E``'s noise).
REPLAYED_VARIANTS: tuple[tuple[str, float | None, float | None, bool], ...] = (
    ("as run", None, None, False),
    ("noise stop", NOISE_STOP_Z, None, False),
    ("keep pi_0", None, NOISE_STOP_Z, False),
    ("both", NOISE_STOP_Z, NOISE_STOP_Z, False),
    ("keep pi_0, mu_E's s.e. too", None, NOISE_STOP_Z, True),
)


def guard_lines(
    store: dict[str, dict[str, Any]], tasks: dict[str, Task] | None = None
) -> list[str]:
    """The mixture's normalised return minus ``pi_0``'s under each replayed variant.

    Per task, projection method, demonstrations and budget: mean +- 95% over seeds, and the
    seeds below ``pi_0`` by more than 0.01, for each of :data:`REPLAYED_VARIANTS`, replayed from
    the stored runs (:func:`replayed_mixture`). ``mu_E``'s standard errors come from the run
    (``expert_feature_standard_errors``) or, given ``tasks``, from its demonstrations recorded
    again.
    """
    from apprenticeship.experiments.report import confidence_interval, format_interval

    labels = [label for label, _, _, _ in REPLAYED_VARIANTS]

    def expert_error(name: str, demos: int, seed: int, run: dict[str, Any]) -> Any:
        if "expert_feature_standard_errors" in run:
            return run["expert_feature_standard_errors"]
        if tasks is None or "feature_expectation_standard_errors" not in run:
            return None
        return expert_feature_standard_error(demonstrations(tasks[name], demos, seed), tasks[name])

    lines = [
        "| task | method | steps x iterations | demos | seeds | pi_0 / expert | "
        + " | ".join(f"{label}: mixture - pi_0 (seeds < -0.01)" for label in labels)
        + " |",
        "|---|---|---|---|---|---|" + "---|" * len(labels),
    ]
    for name in TASK_NAMES:
        task_store = store.get(name, {})
        references = task_store.get("reference", {})
        Runs = list[tuple[dict[str, Any], Any, int]]
        groups: dict[tuple[str, int, tuple[int, ...]], Runs] = {}
        for key, run in task_store.get("runs", {}).items():
            method, demos, seed = parse_key(key)
            if "mixture_returns" not in run or str(seed) not in references:
                continue
            budget = tuple(run.get("budget", ()))
            groups.setdefault((method, demos, budget), []).append(
                (run, references[str(seed)], seed)
            )
        for (method, demos, budget), runs in sorted(
            groups.items(), key=lambda item: _order(item[0])
        ):
            initial = []
            cells = []
            for _, stop_z, keep_z, with_expert in REPLAYED_VARIANTS:
                gains = []
                for run, reference, seed in runs:
                    expert, random = reference["expert_return"], reference["random_return"]
                    start = normalised_return(run["returns"][0], expert, random)
                    errors = expert_error(name, demos, seed, run) if with_expert else None
                    _, value = replayed_mixture(run, stop_z, keep_z, errors)
                    gains.append(normalised_return(value, expert, random) - start)
                    if stop_z is None and keep_z is None:
                        initial.append(start)
                below = sum(1 for gain in gains if gain < -0.01)
                cells.append(f"{format_interval(confidence_interval(gains), 2)} ({below})")
            lines.append(
                f"| {name} | {method} | {shown_budget(budget)} | {demos} | {len(runs)} "
                f"| {format_interval(confidence_interval(initial), 2)} | "
                + " | ".join(cells)
                + " |"
            )
    return lines


def noise_stop_lines(store: dict[str, dict[str, Any]]) -> list[str]:
    """Where the noise stop would have ended each seed's run, against the full run.

    Per task, projection method, demonstrations and budget (as :func:`summarise` groups them):
    the stop's iteration, steps and mixture against the full run's.
    """
    lines = [
        "| task | method | steps x iterations | demos | seeds stopped | iteration "
        "| their env steps, stopped / full | their mixture / expert, stopped | full run |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in TASK_NAMES:
        task_store = store.get(name, {})
        references = task_store.get("reference", {})
        Group = tuple[str, int, tuple[int, ...]]
        groups: dict[Group, list[tuple[int | None, dict[str, Any], float, float]]] = {}
        for key, run in task_store.get("runs", {}).items():
            method, demos, seed = parse_key(key)
            if "mixture_returns" not in run or str(seed) not in references:
                continue
            reference = references[str(seed)]
            expert, random = reference["expert_return"], reference["random_return"]
            budget = tuple(run.get("budget", ()))
            groups.setdefault((method, demos, budget), []).append(
                (noise_stop(run), run, expert, random)
            )
        for (method, demos, budget), runs in sorted(
            groups.items(), key=lambda item: _order(item[0])
        ):
            stopped = [(i, r, e, x) for i, r, e, x in runs if i is not None]
            used = sum(r["environment_steps"][i] for i, r, _, _ in stopped)
            full = sum(r["environment_steps"][-1] for _, r, _, _ in stopped)
            at_stop = [normalised_return(r["mixture_returns"][i], e, x) for i, r, e, x in stopped]
            at_end = [normalised_return(r["mixture_returns"][-1], e, x) for _, r, e, x in stopped]
            iterations = ", ".join(str(i) for i, _, _, _ in stopped) or "-"
            lines.append(
                f"| {name} | {method} | {shown_budget(budget)} | {demos} "
                f"| {len(stopped)}/{len(runs)} | {iterations} "
                + (
                    f"| {used:,.0f} / {full:,.0f} | {np.mean(at_stop):.2f} "
                    f"| {np.mean(at_end):.2f} |"
                    if stopped
                    else "| - | - | - |"
                )
            )
    return lines


def shown_budget(budget: tuple[int, ...]) -> str:
    """``steps x iterations`` of a row's runs (``-`` for cloning, which uses no steps)."""
    return f"{budget[0]:,} x {budget[1]}" if len(budget) == 2 else "-"


def table(store: dict[str, dict[str, Any]], tasks: dict[str, Task], quick: bool) -> str:
    """The Markdown report: one table of every task and method, then warm vs cold per task."""
    from apprenticeship.experiments.report import confidence_interval, format_interval

    lines = [
        "| task | method | steps x iterations | demos | seeds | env steps | wall s | margin t "
        "| t's MC +- | pi_0 / expert | mixture or final / expert | mixture - pi_0 "
        "| best / expert | reached 0.95 after pi_0 | steps to 0.95 | wall s to 0.95 |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    notes = []
    for name in TASK_NAMES:
        task = tasks[name]
        budget = task.budget.quick() if quick else task.budget
        label = f"{name} ({task.learner.upper()})"
        rows = summarise(store.get(name, {}))
        if not rows:
            planned = f"{budget.timesteps:,} x {budget.iterations}"
            lines.append(f"| {label} | not run | {planned} | | | | | | | | | | | | | |")
            continue
        for row in rows:

            def cell(value: Any, digits: int) -> str:
                return "-" if value is None else format_interval(value, digits)

            # GAIL trains PPO whatever the task's learner (the library's GAIL is PPO-based).
            row_label = f"{name} (PPO)" if row["method"] == "GAIL" else label
            lines.append(
                f"| {row_label} | {row['method']} | {shown_budget(row['budget'])} "
                f"| {row['demonstrations']} | {row['seeds']} "
                f"| {row['total_steps']:,.0f} | {cell(row['seconds'], 0)} "
                f"| {cell(row['margin'], 3)} | {cell(row['margin_half_width'], 3)} "
                f"| {cell(row['initial'], 2)} | {cell(row['final'], 2)} "
                f"| {cell(row['gain'], 2)} | {cell(row['best'], 2)} "
                f"| {row['reached']}/{'-' if row['method'] in CLONING_METHODS else row['seeds']} "
                f"| {cell(row['steps_to_level'], 0)} | {cell(row['seconds_to_level'], 0)} |"
            )
        for method in WARM_STARTS:
            pairs = warm_vs_cold(store.get(name, {}), method)
            if not pairs:
                continue
            fractions = [f for _, _, f in pairs]
            within = sum(1 for f in fractions if f is not None and f <= 0.5)
            shown = ", ".join("never" if f is None else f"{f:.2f}" for f in fractions)
            mean = confidence_interval(fractions)
            notes.append(
                f"* {name}, {method}: reached cold's final margin after {shown} of cold's "
                f"steps (seeds {', '.join(str(s) for s, _, _ in pairs)}; mean "
                f"{format_interval(mean, 2)} over the seeds that reached it); "
                f"<= 1/2 in {within}/{len(pairs)} seeds"
            )
    reference_lines = []
    for name in TASK_NAMES:
        references = store.get(name, {}).get("reference", {})
        if references:
            expert = confidence_interval([r["expert_return"] for r in references.values()])
            random = confidence_interval([r["random_return"] for r in references.values()])
            reference_lines.append(
                f"* {name}: expert {format_interval(expert, 1)}, random "
                f"{format_interval(random, 1)} (environment return)"
            )
    return (
        "\n".join(
            [
                *lines,
                "",
                "Warm vs cold (target: <= 1/2 of cold's steps):",
                "",
                *notes,
                "",
                f"The noise stop (``stop_within_noise={NOISE_STOP_Z}``), replayed from the stored "
                "runs: the first iteration whose margin is within 1.96 Monte Carlo standard "
                "errors of 0; steps and mean mixture of the stopped seeds, at the stop and at "
                "the end of the full run:",
                "",
                *noise_stop_lines(store),
                "",
                "Keeping pi_0 unless the mixture beats it beyond the noise "
                f"(``keep_initial_within_noise={NOISE_STOP_Z}``), with and without the noise "
                "stop, replayed from the stored runs: the mixture's normalised return minus "
                "pi_0's (mean +- 95% over seeds; in brackets the seeds below pi_0 by more "
                "than 0.01):",
                "",
                *guard_lines(store, tasks),
                "",
                "References (mean over seeds of the evaluation episodes):",
                "",
                *reference_lines,
            ]
        )
        + "\n"
    )


def plot(store: dict[str, dict[str, Any]], path: Path) -> None:
    """Normalised return vs environment steps per task (mean over seeds, 95% band)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from apprenticeship.experiments.report import confidence_interval

    names = [name for name in TASK_NAMES if store.get(name, {}).get("runs")]
    if not names:
        return
    columns = min(3, len(names))
    rows = -(-len(names) // columns)
    figure, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.2 * rows), squeeze=False)
    for axis in axes.flat[len(names) :]:
        axis.set_visible(False)
    for axis, name in zip(axes.flat, names, strict=False):
        task_store = store[name]
        references = task_store["reference"]
        groups: dict[tuple[str, int], list[tuple[list[float], list[float]]]] = {}
        for key, run in task_store["runs"].items():
            method, demos, seed = parse_key(key)
            reference = references.get(str(seed))
            if reference is None:
                continue
            values = [
                normalised_return(v, reference["expert_return"], reference["random_return"])
                for v in curve(run)
            ]
            if "final_return" in run and "environment_steps" in run:
                values[-1] = normalised_return(
                    run["final_return"], reference["expert_return"], reference["random_return"]
                )
            groups.setdefault((method, demos), []).append(
                (run.get("environment_steps", [0.0]), values)
            )
        for (method, demos), runs in sorted(groups.items(), key=lambda item: _order(item[0])):
            label = f"{method} ({demos})"
            if method in CLONING_METHODS:
                mean, _ = confidence_interval([values[-1] for _, values in runs])
                axis.axhline(mean, linestyle="--", linewidth=1, label=label, color="grey")
                continue
            length = min(len(values) for _, values in runs)
            steps = np.asarray(runs[0][0][:length])
            stacked = np.array([values[:length] for _, values in runs], dtype=float)
            finite = np.where(np.isfinite(stacked), stacked, np.nan)
            mean_curve = np.nanmean(finite, axis=0)
            keep = np.isfinite(mean_curve)
            axis.plot(steps[keep], mean_curve[keep], marker=".", label=label)
            if len(runs) > 1:
                bands = [confidence_interval(list(column)) for column in finite.T]
                half = np.array([h if h is not None else 0.0 for _, h in bands])
                axis.fill_between(
                    steps[keep], (mean_curve - half)[keep], (mean_curve + half)[keep], alpha=0.15
                )
        axis.axhline(1.0, color="black", linewidth=0.8)
        axis.axhline(EXPERT_LEVEL, color="black", linewidth=0.5, linestyle=":")
        axis.set_title(name, fontsize=9)
        axis.set_xlabel("environment steps", fontsize=8)
        axis.set_ylabel("normalised return", fontsize=8)
        axis.set_ylim(-0.2, 1.15)
        axis.tick_params(labelsize=7)
        axis.legend(fontsize=6)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=72)
    plt.close(figure)


# --- the store and the command -------------------------------------------------------------


def load_store(directory: Path, name: str) -> dict[str, Any]:
    """The runs stored in ``directory/NAME.json`` (empty if there is none)."""
    path = directory / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else {}


def save_entry(directory: Path, name: str, section: str, key: str, value: Any) -> None:
    """Add one entry to ``directory/NAME.json``, replacing the file atomically.

    The file is re-read first: other processes may have added theirs.
    """
    directory.mkdir(parents=True, exist_ok=True)
    stored = load_store(directory, name)
    stored.setdefault(section, {})[key] = value
    temporary = directory / f".{name}.{os.getpid()}.json"
    temporary.write_text(json.dumps(stored, indent=1))
    temporary.replace(directory / f"{name}.json")


def argument_parser() -> argparse.ArgumentParser:
    """The command line of this script."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=list(TASK_NAMES), choices=TASK_NAMES)
    parser.add_argument(
        "--methods", nargs="+", default=list(DEFAULT_METHODS), choices=list(METHODS)
    )
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument(
        "--demonstrations",
        nargs="+",
        type=int,
        help="episodes for the learners other than BC (5, and each task's warm_budgets counts "
        "for projection warm); given, exactly these counts",
    )
    parser.add_argument("--bc-demonstrations", nargs="+", type=int, default=[1, 5, 20])
    parser.add_argument("--evaluation-episodes", type=int, default=10)
    parser.add_argument("--return-episodes", type=int, default=10)
    parser.add_argument("--bc-epochs", type=int, default=30)
    parser.add_argument("--timesteps", type=int, help="steps per iteration (each task's own)")
    parser.add_argument("--iterations", type=int, help="outer iterations (each task's own)")
    parser.add_argument("--quick", action="store_true", help="a smoke run (see the docstring)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/deep"))
    parser.add_argument("--report-only", action="store_true")
    return parser


def main(argv: Sequence[str] | None = None) -> None:
    """Parse the command line, run the missing runs and print the summary tables."""
    parser = argument_parser()
    args = parser.parse_args(argv)
    if args.bc_epochs < 1:
        parser.error(f"--bc-epochs must be >= 1, got {args.bc_epochs}")

    import torch

    torch.set_num_threads(args.threads)
    out = args.out / "quick" if args.quick else args.out
    if args.quick:
        args.seeds, args.demonstrations = args.seeds[:1], [2]
        args.bc_demonstrations = [2]
        args.evaluation_episodes = args.return_episodes = 3
        args.bc_epochs = 5
    tasks = make_tasks()
    for name in [] if args.report_only else args.tasks:
        task = tasks[name]
        budget = task.budget.quick() if args.quick else task.budget
        budget = Budget(args.timesteps or budget.timesteps, args.iterations or budget.iterations)
        settings = Settings(budget, args.evaluation_episodes, args.return_episodes, args.bc_epochs)
        for seed in args.seeds:
            if str(seed) not in load_store(out, name).get("reference", {}):
                save_entry(
                    out, name, "reference", str(seed), reference_returns(task, settings, seed)
                )
            for method in [m for m in args.methods if applies(m, task)]:
                counts = (
                    args.bc_demonstrations
                    if method in CLONING_METHODS
                    else args.demonstrations or [5]
                )
                more = task.warm_budgets if method == "projection warm" else {}
                if args.timesteps or args.iterations:
                    more = {}  # an explicit budget is every cell's budget
                if args.demonstrations is None and method not in CLONING_METHODS:
                    counts = [*counts, *(c for c in more if c not in counts)]
                for count in counts:
                    key = run_key(method, count, seed)
                    if key in load_store(out, name).get("runs", {}):
                        continue
                    print(f"{name}: {key} ...", flush=True)
                    chosen = replace(settings, budget=more[count]) if count in more else settings
                    demos = demonstrations(task, count, seed)
                    run = METHODS[method](task, demos, chosen, seed)
                    run["budget"] = [chosen.budget.timesteps, chosen.budget.iterations]
                    save_entry(out, name, "runs", key, run)
    store = {name: load_store(out, name) for name in TASK_NAMES}
    text = table(store, tasks, args.quick)
    print(text)
    (out / "table.md").write_text(text)
    plot(store, out / "figure.png")


if __name__ == "__main__":
    main()
