"""A live learning run: the library's algorithm in a worker thread, paced by its callback.

Projection, max-margin and MWAL are the library's own single calls (:func:`apprenticeship.
projection`, :func:`apprenticeship.max_margin`, :func:`apprenticeship.mwal`) over an
:class:`apprenticeship.TabularInnerLoop`; their ``callback`` publishes each iteration and, in step
mode, waits for the next "step" before the loop goes on, so what the page shows is exactly what
one uninterrupted call computes. Cancelling raises inside the callback and ends the call. MaxEnt
(:func:`apprenticeship.maxent_irl`, whose L-BFGS has no callback) advances by calls of
``maxent_irl(..., initial_weights=theta, max_iterations=MAXENT_CHUNK)`` warm-started from the
previous step's ``theta``: the same concave objective and optimum as one call, though L-BFGS's
curvature memory restarts at every step.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import apprenticeship as ap
from apprenticeship.playground.present import Presenter
from apprenticeship.playground.world import GridWorld

ALGORITHMS = ("projection", "max_margin", "mwal", "maxent")
#: L-BFGS iterations of :func:`apprenticeship.maxent_irl` per MaxEnt step of the page.
MAXENT_CHUNK = 3


class RunCancelledError(Exception):
    """Raised inside the library's callback to end a cancelled run."""


class RecordingInnerLoop:
    """A :class:`apprenticeship.TabularInnerLoop` that remembers the policies it returned."""

    def __init__(self, inner: ap.TabularInnerLoop) -> None:
        self.inner = inner
        self.policies: list[ap.TabularPolicy] = []

    @property
    def n_features(self) -> int:
        """``k``."""
        return self.inner.n_features

    @property
    def gamma(self) -> float:
        """The discount."""
        return self.inner.gamma

    def initial_policy(self) -> ap.TabularPolicy:
        """The uniformly random ``pi_0``."""
        return self.inner.initial_policy()

    def evaluate(
        self, policy: ap.TabularPolicy, rng: np.random.Generator
    ) -> ap.InnerLoopResponse[ap.TabularPolicy]:
        """Evaluate ``policy`` exactly, and remember it."""
        response = self.inner.evaluate(policy, rng)
        self.policies.append(response.policy)
        return response

    def best_response(
        self, weights: np.ndarray, rng: np.random.Generator
    ) -> ap.InnerLoopResponse[ap.TabularPolicy]:
        """Plan for ``w . phi``, and remember the policy."""
        response = self.inner.best_response(weights, rng)
        self.policies.append(response.policy)
        return response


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
    ) -> None:
        self.world = world
        self.algorithm = algorithm
        self.eps = eps
        self.max_iterations = max_iterations
        self.demonstrations = world.demonstrations()
        self.mu_expert = world.mu_expert(self.demonstrations)
        self.presenter = Presenter(world, self.demonstrations, self.mu_expert, algorithm, eps)
        self.events: list[dict[str, Any]] = [{**self.presenter.header, "index": 0}]
        self.state = "running"
        self.result: ap.ApprenticeshipResult | None = None
        self.mixture: ap.MixturePolicy | ap.TabularPolicy | None = None
        self._condition = threading.Condition()
        #: Iterations (0, 1, ...) the person has allowed so far; ``None``: no pacing.
        self._allowed: int | None = 1 if step_mode else None
        self.published = 0  # iteration events so far
        self._cancelled = False
        self._iteration_start = time.perf_counter()
        self._thread = threading.Thread(target=self._main, name="playground-run", daemon=True)

    def start(self) -> None:
        """Start the worker thread."""
        self._thread.start()

    # ------------------------------------------------------------------ control
    def step(self) -> int:
        """Allow one more iteration (step mode); returns how many iterations are then allowed
        (the iteration count to wait for)."""
        with self._condition:
            if self._allowed is not None:
                self._allowed = max(self._allowed, self.published) + 1
            self._condition.notify_all()
            return self.published + 1 if self._allowed is None else self._allowed

    def resume(self) -> None:
        """Run on to convergence without pausing."""
        with self._condition:
            self._allowed = None
            self._condition.notify_all()

    def cancel(self) -> None:
        """Stop the run at the next iteration boundary."""
        with self._condition:
            self._cancelled = True
            self._condition.notify_all()

    @property
    def finished(self) -> bool:
        """Whether the run is over (done, cancelled or failed)."""
        return self.state in ("done", "cancelled", "error")

    def events_since(self, index: int, timeout: float) -> list[dict[str, Any]]:
        """Events from ``index`` on, waiting up to ``timeout`` seconds for one to appear."""
        with self._condition:
            if len(self.events) <= index and not self.finished:
                self._condition.wait(timeout)
            return self.events[index:]

    def wait_for(self, iterations: int, timeout: float) -> bool:
        """Wait until ``iterations`` iteration events exist or the run is over (or stopped
        pacing); whether that happened in time."""
        deadline = time.monotonic() + timeout
        with self._condition:
            while self.published < iterations and not self.finished:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._condition.wait(remaining)
            return True

    def join(self, timeout: float) -> None:
        """Wait for the worker thread."""
        self._thread.join(timeout)

    # ------------------------------------------------------------------ worker
    def _publish(self, event: dict[str, Any]) -> None:
        with self._condition:
            event["index"] = len(self.events)
            self.events.append(event)
            if event["type"] == "iteration":
                self.published += 1
            self._condition.notify_all()

    def _gate(self) -> None:
        """Wait for permission to compute the next iteration; raise when cancelled."""
        with self._condition:
            while (
                self._allowed is not None
                and self.published >= self._allowed
                and not self._cancelled
            ):
                self.state = "waiting"
                self._condition.notify_all()
                self._condition.wait()
            if self._cancelled:
                raise RunCancelledError
            self.state = "running"
        self._iteration_start = time.perf_counter()

    def _main(self) -> None:
        try:
            if self.algorithm == "maxent":
                self._run_maxent()
            else:
                self._run_outer()
        except RunCancelledError:
            self._finish("cancelled", {"type": "cancelled"})
        except Exception as error:  # the library refused the inputs: report, don't crash
            self._finish("error", {"type": "error", "message": f"{type(error).__name__}: {error}"})

    def _finish(self, state: str, event: dict[str, Any]) -> None:
        with self._condition:
            self.state = state
            event["index"] = len(self.events)
            self.events.append(event)
            self._condition.notify_all()

    def _callback(self, recorder: RecordingInnerLoop) -> Callable[[ap.IterationRecord], None]:
        def callback(record: ap.IterationRecord) -> None:
            seconds = time.perf_counter() - self._iteration_start
            policy = recorder.policies[record.iteration]
            event = self.presenter.outer_iteration(record, policy, seconds)
            self._publish(event)
            self._gate()

        return callback

    def _run_outer(self) -> None:
        recorder = RecordingInnerLoop(ap.TabularInnerLoop(self.world.mdp))
        callback = self._callback(recorder)
        common: dict[str, Any] = {"seed": 0, "callback": callback}
        if self.algorithm == "mwal":
            result = ap.mwal(
                self.mu_expert, recorder, eps=self.eps, n_iterations=self.max_iterations, **common
            )
        else:
            run = ap.projection if self.algorithm == "projection" else ap.max_margin
            result = run(
                self.mu_expert, recorder, eps=self.eps, max_iterations=self.max_iterations, **common
            )
        self.result = result
        self.mixture = result.mixture_policy()
        self._finish("done", self.presenter.outer_done(result, self.mixture))

    def _run_maxent(self) -> None:
        mdp = self.world.mdp
        uniform = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
        self._publish(
            self.presenter.maxent_start(uniform, time.perf_counter() - self._iteration_start)
        )
        self._gate()
        fitted: ap.MaxEntResult | None = None
        theta = np.zeros(mdp.n_features)
        lbfgs_iterations = 0
        for iteration in range(1, self.max_iterations + 1):
            fitted = ap.maxent_irl(
                mdp, self.demonstrations, initial_weights=theta, max_iterations=MAXENT_CHUNK
            )
            theta = fitted.weights
            lbfgs_iterations += fitted.iterations
            seconds = time.perf_counter() - self._iteration_start
            event = self.presenter.maxent_iteration(iteration, fitted, seconds)
            event["lbfgs_iterations"] = lbfgs_iterations
            self._publish(event)
            if fitted.converged or fitted.diverged:
                break
            self._gate()
        assert fitted is not None
        self.mixture = fitted.policy
        self._finish("done", self.presenter.maxent_done(fitted))
