"""A live learning run: the library's algorithm taken one step at a time with ``next()``.

Projection, max-margin and MWAL are the library's own step iterators
(:func:`apprenticeship.apprenticeship_learning_steps`, :func:`apprenticeship.mwal_steps`) over an
:class:`apprenticeship.TabularInnerLoop`: each ``next()`` computes one iteration, whose step
carries its record and its policy, so what the page shows is exactly what one uninterrupted
:func:`apprenticeship.projection` (or ``max_margin``, ``mwal``) call computes. MaxEnt is one
plain :func:`apprenticeship.maxent_irl` call whose ``callback`` collects every L-BFGS iterate
(L-BFGS keeps its curvature memory and the planners their warm starts); the page then shows
those iterates one per step, the same trajectory as the call without the page.

A run is a generator of event batches, advanced by a worker thread only between steps: a
"step" asks for one more batch, "run to the end" for all of them, and "cancel" raises a flag
that the worker reads before each step (and MaxEnt's callback answers with ``True``, which
stops L-BFGS). Nothing waits inside the library.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from typing import Any

import apprenticeship as ap
from apprenticeship.playground.present import Presenter
from apprenticeship.playground.world import GridWorld

ALGORITHMS = ("projection", "max_margin", "mwal", "maxent")
#: z of the noise floor: projection and max-margin stop once ``t - z se(t) <= eps``.
NOISE_Z = 1.96

#: The events of one step: an iteration's, and after the last iteration also the "done" event.
Batch = list[dict[str, Any]]


class Run:
    """One run of one algorithm on a session's demonstrations (thread-safe)."""

    def __init__(
        self,
        world: GridWorld,
        algorithm: str,
        *,
        eps: float,
        max_iterations: int,
        step_mode: bool,
        stop_within_noise: bool = True,
    ) -> None:
        self.world = world
        self.algorithm = algorithm
        self.eps = eps
        self.max_iterations = max_iterations
        self.demonstrations = world.demonstrations()
        #: The grid started from the demonstrations' own start distribution.
        self.mdp = world.learner_mdp(self.demonstrations)
        self.mu_expert = world.mu_expert(self.demonstrations)
        self.expert_error = world.expert_standard_error(self.demonstrations)
        self.stop_within_noise = stop_within_noise
        self.presenter = Presenter(
            world, self.mdp, self.demonstrations, self.mu_expert, algorithm, eps, self.expert_error
        )
        self.events: list[dict[str, Any]] = [{**self.presenter.header, "index": 0}]
        self.state = "running"
        self.result: ap.ApprenticeshipResult | None = None
        self.mixture: ap.MixturePolicy | ap.TabularPolicy | None = None
        self.published = 0  # iteration events so far
        self._batches = self._maxent_batches() if algorithm == "maxent" else self._outer_batches()
        #: Guards the bookkeeping below (never held while a step computes).
        self._lock = threading.Lock()
        #: Steps asked for and not yet taken; ``None``: run to the end.
        self._pending: int | None = 1 if step_mode else None
        self._requested = 1  # steps asked for in all (step mode)
        self._taken = 0  # steps taken
        self._cancelled = False
        self._worker: threading.Thread | None = None

    def start(self) -> None:
        """Take the first step (iteration 0), or every step in run mode, in a worker thread."""
        with self._lock:
            self._wake()

    # ------------------------------------------------------------------ control
    def step(self) -> int:
        """Ask for one more step.

        Returns how many steps are then asked for in all (the count :meth:`wait_for` waits
        for).
        """
        with self._lock:
            if self._pending is not None and not self.finished:
                self._pending += 1
                self._requested += 1
                self._wake()
            return self._requested

    def resume(self) -> None:
        """Run on to the end without pausing."""
        with self._lock:
            if not self.finished:
                self._pending = None
                self._wake()

    def cancel(self) -> None:
        """Stop the run before its next step (MaxEnt: also at L-BFGS's next iteration)."""
        with self._lock:
            if self.finished:
                return
            self._cancelled = True
            if self._worker is None:
                self._finish("cancelled", {"type": "cancelled"})

    @property
    def finished(self) -> bool:
        """Whether the run is over (done, cancelled or failed)."""
        return self.state in ("done", "cancelled", "error")

    def wait_for(self, steps: int, timeout: float) -> bool:
        """Wait until ``steps`` steps are taken, the run is over or nothing computes any more.

        Returns whether that happened in time.
        """
        deadline = time.monotonic() + timeout
        while self._taken < steps and not self.finished:
            worker = self._worker
            remaining = deadline - time.monotonic()
            if worker is None:
                return True
            if remaining <= 0:
                return False
            worker.join(min(remaining, 0.05))
        return True

    def join(self, timeout: float) -> None:
        """Wait for the worker thread, if one is computing."""
        worker = self._worker
        if worker is not None:
            worker.join(timeout)

    # ------------------------------------------------------------------ worker
    def _wake(self) -> None:
        """Start a worker if steps are wanted and none is computing (under the lock)."""
        if self._worker is None and not self.finished and self._pending != 0:
            self._worker = threading.Thread(target=self._work, name="playground-run", daemon=True)
            self._worker.start()

    def _work(self) -> None:
        """Take the steps asked for, one ``next()`` at a time, checking for a cancel between."""
        while True:
            with self._lock:
                if self._cancelled and not self.finished:
                    self._finish("cancelled", {"type": "cancelled"})
                if self.finished or self._pending == 0:
                    if not self.finished:
                        self.state = "waiting"
                    self._worker = None
                    return
                if self._pending is not None:
                    self._pending -= 1
                self.state = "running"
            try:
                batch = next(self._batches)
            except Exception as error:  # the library refused the inputs: report, don't crash
                batch = [{"type": "error", "message": f"{type(error).__name__}: {error}"}]
            with self._lock:
                self._taken += 1
                if self._cancelled:
                    continue
                for event in batch:
                    if event["type"] in ("done", "error"):
                        self._finish(event["type"], event)
                    else:
                        self._publish(event)

    def _publish(self, event: dict[str, Any]) -> None:
        event["index"] = len(self.events)
        self.events.append(event)
        if event["type"] == "iteration":
            self.published += 1

    def _finish(self, state: str, event: dict[str, Any]) -> None:
        self.state = state
        event["index"] = len(self.events)
        self.events.append(event)

    # ------------------------------------------------------------------ the algorithms
    def _outer_batches(self) -> Iterator[Batch]:
        inner = ap.TabularInnerLoop(self.mdp)
        noise: dict[str, Any] = {}
        if self.expert_error is not None:  # each margin's standard error, from mu_E's
            noise["expert_standard_error"] = self.expert_error
            if self.stop_within_noise:  # stop once the margin is within mu_E's noise
                noise["stop_within_noise"] = NOISE_Z
        if self.algorithm == "mwal":
            steps = ap.mwal_steps(
                self.mu_expert, inner, eps=self.eps, n_iterations=self.max_iterations, seed=0
            )
        else:
            steps = ap.apprenticeship_learning_steps(
                self.mu_expert,
                inner,
                algorithm="projection" if self.algorithm == "projection" else "max_margin",
                eps=self.eps,
                max_iterations=self.max_iterations,
                seed=0,
                **noise,
            )
        clock = time.perf_counter()  # each step's time: from the resuming next() to its event
        for step in steps:
            event = self.presenter.outer_iteration(
                step.record, step.policy, time.perf_counter() - clock
            )
            if not step.last:
                yield [event]
                clock = time.perf_counter()
                continue
            result = steps.result()
            self.result = result
            self.mixture = result.mixture_policy()
            yield [event, self.presenter.outer_done(result, self.mixture)]

    def _maxent_batches(self) -> Iterator[Batch]:
        mdp = self.mdp
        started = time.perf_counter()
        uniform = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
        yield [self.presenter.maxent_start(uniform, time.perf_counter() - started)]
        iterates: list[ap.MaxEntIterate] = []

        def collect(iterate: ap.MaxEntIterate) -> bool:
            iterates.append(iterate)
            return self._cancelled  # True stops L-BFGS: the run was cancelled

        fitted = ap.maxent_irl(
            mdp, self.demonstrations, max_iterations=self.max_iterations, callback=collect
        )
        self.mixture = fitted.policy
        done = self.presenter.maxent_done(fitted)
        previous = 0.0
        for iterate in iterates:
            seconds, previous = iterate.seconds - previous, iterate.seconds
            event = self.presenter.maxent_iteration(iterate, seconds)
            yield [event, done] if iterate is iterates[-1] else [event]
        if not iterates:
            yield [done]
