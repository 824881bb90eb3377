"""GAIL on a Gymnasium environment from recorded demonstrations, saved like the other runs.

The engine of ``apprenticeship learn --env ENV_ID --demos FILE --algorithm gail``: read the
demonstrations (any format :func:`~apprenticeship.experiments.learn_gym.load_demonstrations_file`
reads), train PPO by GAIL (:func:`~apprenticeship.baselines.gail.gail`), and with ``out`` commit
the policy's parameters (``policy.npz``, plain arrays: no pickle) and the summary
(``summary.json``) under one manifest. Needs the ``deep`` extra.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from apprenticeship.data.storage import DirectoryWriter
from apprenticeship.experiments.learn_gym import load_demonstrations_file

#: What a GAIL run's directory holds (its manifest's kind).
GAIL_RUN_KIND = "gail run"


@dataclass(frozen=True)
class GailSummary:
    """What ``apprenticeship learn --algorithm gail`` reports (also its ``--json`` output).

    Per round: the environment steps so far, the discriminator's accuracy and the learner's mean
    return.
    """

    environment: str
    algorithm: str
    iterations: int
    environment_steps: list[int]
    discriminator_accuracy: list[float]
    learner_return: list[float]


def learn_gail(
    env_id: str,
    demonstrations_path: str | Path,
    *,
    rounds: int = 10,
    steps: int = 2048,
    n_envs: int = 4,
    gamma: float = 0.99,
    seed: int = 0,
    demos_format: str = "auto",
    out: Path | None = None,
) -> GailSummary:
    """Train PPO by GAIL on ``env_id`` for ``rounds`` rounds of ``steps`` environment steps.

    Args:
        env_id: a registered Gymnasium id.
        demonstrations_path: the expert's demonstrations.
        rounds: GAIL's rounds (each PPO training, then discriminator updates).
        steps: the environment steps of PPO per round.
        n_envs: the parallel environments PPO collects from.
        gamma: the discount.
        seed: seeds the environments, PPO and the discriminator.
        demos_format: the format of the demonstrations (``"auto"``: told from the contents).
        out: commit ``policy.npz`` and ``summary.json`` there (``None``: save nothing).
    """
    import gymnasium

    import apprenticeship.envs  # noqa: F401 - registers the package's environments
    from apprenticeship.baselines.gail import gail

    trained = gail(
        lambda: gymnasium.make(env_id),
        load_demonstrations_file(demonstrations_path, demos_format),
        rounds=rounds,
        steps=steps,
        n_envs=n_envs,
        gamma=gamma,
        seed=seed,
    )
    log = trained.log
    summary = GailSummary(
        environment=env_id,
        algorithm="gail",
        iterations=len(log.environment_steps),
        environment_steps=list(log.environment_steps),
        discriminator_accuracy=list(log.discriminator_accuracy),
        learner_return=list(log.learner_return),
    )
    if out is not None:
        # The policy's parameters as plain arrays (no SB3 zip: loading one unpickles), committed
        # with the summary under one manifest.
        writer = DirectoryWriter(out, GAIL_RUN_KIND)
        state = trained.model.policy.state_dict()
        writer.add_npz("policy.npz", {name: tensor.cpu().numpy() for name, tensor in state.items()})
        writer.add_json("summary.json", asdict(summary))
        writer.commit()
    return summary
