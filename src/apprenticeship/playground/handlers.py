"""The playground's operations on a session, independent of the web framework.

Each handler takes the session and the validated JSON body (a mapping) and returns what the
endpoint answers; the app runs them in a worker thread under the session's lock.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

import apprenticeship as ap
from apprenticeship.playground import files
from apprenticeship.playground.limits import (
    MAX_ANIMATION_STEPS,
    MAX_ITERATIONS,
    MAX_MAXENT_ITERATIONS,
    BadRequestError,
    get_choice,
    get_float,
    get_int,
)
from apprenticeship.playground.runs import ALGORITHMS, NOISE_Z, Run
from apprenticeship.playground.sessions import Session
from apprenticeship.playground.world import GridConfig, GridWorld

Body = Mapping[str, Any]


def grid_summary(session: Session, body: Body) -> dict[str, Any]:
    """The world as the page draws it, and the run's state."""
    summary = session.world.summary()
    summary["run"] = run_status(session)
    return summary


def configure(session: Session, body: Body) -> dict[str, Any]:
    """A new gridworld (size, macrocells, gamma, slip, seed); demonstrations are dropped."""
    session.require_idle()
    session.world = GridWorld(GridConfig.from_request(body))
    session.run = None
    session.loaded_result = None
    return grid_summary(session, body)


def set_reward(session: Session, body: Body) -> dict[str, Any]:
    """Change the hidden true reward."""
    session.require_idle()
    session.world.set_reward(body)
    return grid_summary(session, body)


def demo_start(session: Session, body: Body) -> dict[str, Any]:
    """Begin a hand-made trajectory."""
    session.require_idle()
    session.world.finish()
    return {"state": session.world.start(body)}


def demo_step(session: Session, body: Body) -> dict[str, Any]:
    """One demonstrated move (the noisy dynamics decide where it lands)."""
    session.require_idle()
    return session.world.step(body)


def demo_finish(session: Session, body: Body) -> dict[str, Any]:
    """Keep the trajectory in progress."""
    session.require_idle()
    session.world.finish()
    return grid_summary(session, body)


def demo_discard(session: Session, body: Body) -> dict[str, Any]:
    """Drop the trajectory in progress."""
    session.require_idle()
    session.world.discard()
    return grid_summary(session, body)


def demo_expert(session: Session, body: Body) -> dict[str, Any]:
    """Let the optimal expert demonstrate ``m`` trajectories."""
    session.require_idle()
    session.world.finish()
    session.world.expert_demonstrations(body)
    return grid_summary(session, body)


def demo_clear(session: Session, body: Body) -> dict[str, Any]:
    """Forget the demonstrations."""
    session.require_idle()
    session.world.clear()
    return grid_summary(session, body)


# ---------------------------------------------------------------------- runs
def run_start(session: Session, body: Body) -> dict[str, Any]:
    """Start a run.

    The request gives ``algorithm``, ``eps``, ``max_iterations``, ``mode`` (step or run) and
    ``stop_within_noise`` (default true: projection and max-margin also stop once the margin is
    within ``mu_E``'s noise).
    """
    session.require_idle()
    algorithm = get_choice(body, "algorithm", "projection", ALGORITHMS)
    cap = MAX_MAXENT_ITERATIONS if algorithm == "maxent" else MAX_ITERATIONS
    max_iterations = get_int(body, "max_iterations", min(30, cap), 1, cap)
    mode = get_choice(body, "mode", "step", ("step", "run"))
    world = session.world
    default_eps = 0.01 / (1.0 - world.mdp.gamma)
    eps = get_float(body, "eps", default_eps, 0.0, 1e6)
    if algorithm == "mwal" and eps == 0.0:
        raise BadRequestError("MWAL needs eps > 0")
    noise = body.get("stop_within_noise", True)
    if not isinstance(noise, bool):
        raise BadRequestError("stop_within_noise must be true or false")
    world.finish()
    session.run = Run(
        world,
        algorithm,
        eps=eps,
        max_iterations=max_iterations,
        step_mode=mode == "step",
        stop_within_noise=noise,
    )
    session.loaded_result = None
    session.run.start()
    return run_status(session)


def _run(session: Session) -> Run:
    if session.run is None:
        raise BadRequestError("no run: start one first", 409)
    return session.run


def run_step(session: Session, body: Body) -> dict[str, Any]:
    """Ask for one more iteration; with ``wait`` (default), answer once it is computed.

    Called without the session lock (see :data:`UNLOCKED`): the wait must not block the tab's
    other requests, such as a cancel.
    """
    with session.lock:
        run = _run(session)
        if run.finished:
            raise BadRequestError(f"the run is {run.state}", 409)
        count = len(run.events)
        target = run.step()
    if body.get("wait", True) is not False:
        run.wait_for(target, timeout=30.0)
    return {**run_status(session), "events": run.events[count:]}


def run_resume(session: Session, body: Body) -> dict[str, Any]:
    """Run on to convergence (or ``max_iterations``)."""
    run = _run(session)
    if run.finished:
        raise BadRequestError(f"the run is {run.state}", 409)
    run.resume()
    return run_status(session)


def run_cancel(session: Session, body: Body) -> dict[str, Any]:
    """Cancel the run in progress (a finished run stays as it is); called without the lock."""
    with session.lock:
        run = _run(session)
    run.cancel()
    run.join(timeout=30.0)
    return run_status(session)


def run_events(session: Session, since: int) -> dict[str, Any]:
    """The run's events from ``since`` on."""
    run = _run(session)
    return {**run_status(session), "events": run.events[since:]}


def run_status(session: Session) -> dict[str, Any]:
    """The run's algorithm, state and number of events (``{"state": "none"}`` without a run)."""
    run = session.run
    if run is None:
        return {"state": "none"}
    return {
        "algorithm": run.algorithm,
        "state": run.state,
        "n_events": len(run.events),
        "eps": run.eps,
        "max_iterations": run.max_iterations,
        "noise_z": NOISE_Z if run.expert_error is not None and run.algorithm != "mwal" else None,
        "stop_within_noise": run.stop_within_noise,
    }


# ---------------------------------------------------------------------- animation
def _mixture(session: Session) -> ap.MixturePolicy | ap.TabularPolicy:
    if session.loaded_result is not None:
        result = session.loaded_result
        assert isinstance(result, ap.ApprenticeshipResult)
        return result.mixture_policy()
    run = _run(session)
    if run.mixture is not None:
        return run.mixture
    snapshot = run.presenter.snapshot
    if snapshot is None:
        raise BadRequestError("the run has no policy yet", 409)
    policies, weights = snapshot
    return ap.MixturePolicy(list(policies), weights)


def scoring_mdp(session: Session) -> ap.TabularMDP:
    """The grid the apprentice is scored on.

    It starts from the demonstrations' own starts (the run's, else the current demonstrations'),
    or from the grid's uniform ``D`` without any.
    """
    if session.run is not None:
        return session.run.mdp
    world = session.world
    return world.learner_mdp(world.demonstrations()) if world.trajectories else world.mdp


def rollout(session: Session, body: Body) -> dict[str, Any]:
    """One episode of the mixture policy (a component drawn at ``t = 0``), for the animation."""
    steps = get_int(body, "steps", 200, 1, MAX_ANIMATION_STEPS)
    world = session.world
    mixture = _mixture(session)
    if mixture.n_states != world.mdp.n_states:
        raise BadRequestError("the policy belongs to a grid of another size", 409)
    mdp = scoring_mdp(session)
    demos = ap.rollout(mdp, mixture, 1, steps, world.rng)
    states = demos.observations
    discounts = world.mdp.gamma ** np.arange(states.shape[0])
    true = ap.FeatureWeights(world.true_weights)
    return {
        "states": states.tolist(),
        "actions": demos.actions.tolist(),
        "component": demos.metadata.get("components", [0])[0],
        "episode_return": float(discounts @ world.true_state_rewards[states]),
        "mixture_value": float(ap.expected_return(mdp, mixture, true)),
        "expert_value": float(ap.expected_return(mdp, world.expert.policy, true)),
    }


# ---------------------------------------------------------------------- files
def export_demonstrations(session: Session) -> bytes:
    """The demonstrations in the library's ``.npz`` format."""
    world = session.world
    world.finish()
    return files.demonstrations_to_bytes(world.demonstrations())


def export_result(session: Session) -> bytes:
    """The finished result, zipped (projection, max-margin, MWAL)."""
    if session.loaded_result is not None:
        assert isinstance(session.loaded_result, ap.ApprenticeshipResult)
        return files.result_to_bytes(session.loaded_result)
    run = _run(session)
    if run.result is None:
        if run.algorithm == "maxent":
            raise BadRequestError("MaxEnt does not produce an ApprenticeshipResult to export", 409)
        raise BadRequestError("the run has not finished: run it to the end first", 409)
    return files.result_to_bytes(run.result)


def import_demonstrations(session: Session, payload: bytes) -> dict[str, Any]:
    """Add the demonstrations of an uploaded ``.npz``."""
    session.require_idle()
    demos = files.demonstrations_from_bytes(payload)
    session.world.finish()
    session.world.add(demos)
    return grid_summary(session, {})


def import_result(session: Session, payload: bytes) -> dict[str, Any]:
    """Load an uploaded result zip, checked against this grid, for its numbers and animation."""
    session.require_idle()
    result = files.result_from_bytes(payload)
    mdp = session.world.mdp
    if result.mu_expert.shape != (mdp.n_features,):
        raise BadRequestError(f"the result has {result.mu_expert.shape[0]} features, this grid has "
                         f"{mdp.n_features}")  # fmt: skip
    if not all(isinstance(policy, ap.TabularPolicy) for policy in result.policies) or any(
        policy.probabilities.shape != (mdp.n_states, mdp.n_actions) for policy in result.policies
    ):
        raise BadRequestError("the result's policies do not belong to this grid's size")
    session.loaded_result = result
    true = ap.FeatureWeights(session.world.true_weights)
    mdp = scoring_mdp(session)
    return {
        "algorithm": result.algorithm,
        "margins": result.margins,
        "eps": result.eps,
        "stop_reason": result.stop_reason,
        "mixture_weights": result.mixture_weights.tolist(),
        "guarantee": result.guarantee,
        "mixture_value": float(ap.expected_return(mdp, result.mixture_policy(), true)),
    }


#: Handlers that take the session lock themselves, around their short critical sections only.
UNLOCKED = frozenset({run_step, run_cancel})
