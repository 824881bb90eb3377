"""Prove the round trip between this library's files and the real imitation 1.0.1.

imitation pins gymnasium 0.29, so it lives in its own virtualenv (torch pinned first, else pip
pulls a multi-GB CUDA build)::

    python3 -m venv /tmp/imitation-venv
    /tmp/imitation-venv/bin/pip install torch==2.13.0
    /tmp/imitation-venv/bin/pip install imitation==1.0.1

Then, from the repository with this library importable::

    python scripts/check_imitation_interop.py [--imitation-python /tmp/imitation-venv/bin/python]

What it checks:

1. here: CartPole demonstrations from the scripted ``cartpole-balance`` expert, written with
   :func:`apprenticeship.data.interop.save_imitation_npz`;
2. in imitation's virtualenv (this file run with ``--imitation-side``): ``serialize.load`` reads
   them as ``TrajectoryWithRew`` (same observations, actions, rewards, terminal flags; and it
   fails with ``KeyError: 'infos'`` on a file written with ``infos=False``, as every file of our
   writer did before),
   ``rollout.rollout_stats`` summarises them, behavioural cloning (``imitation.algorithms.bc``)
   trains on them for a few batches, and the trajectories are written back in imitation's
   ``.npz`` layout (``obs``, ``acts``, ``infos``, ``terminal``, ``indices``, ``rews``) and with
   ``serialize.save`` (a Hugging Face ``datasets`` directory);
3. here: :func:`apprenticeship.data.interop.load_imitation_npz` reads imitation's ``.npz`` back (its
   pickled ``infos`` skipped unread) equal to the original, and the ``datasets`` directory is
   refused with a clear message (reading it is not supported).

Exit status 0 when every check holds; each check prints one line.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

DEFAULT_PYTHON = "/tmp/imitation-venv/bin/python"


def imitation_side(folder: Path) -> None:
    """Run inside imitation's virtualenv: load, use and re-save our file."""
    import gymnasium as gym
    import imitation
    import numpy as np
    from imitation.algorithms import bc
    from imitation.data import rollout, serialize
    from imitation.util import logger

    trajectories = serialize.load(folder / "ours_imitation.npz")
    expected = np.load(folder / "expected.npz")
    offsets = expected["offsets"]
    assert len(trajectories) == len(offsets) - 1
    for index, trajectory in enumerate(trajectories):
        start, stop = offsets[index], offsets[index + 1]
        np.testing.assert_array_equal(
            trajectory.obs, expected["observations"][start + index : stop + index + 1]
        )
        np.testing.assert_array_equal(trajectory.acts, expected["actions"][start:stop])
        np.testing.assert_allclose(trajectory.rews, expected["rewards"][start:stop])
        assert trajectory.terminal == bool(expected["terminated"][index])
        assert len(trajectory.infos) == len(trajectory.acts)
    print(
        f"imitation {imitation.__version__}: serialize.load read {len(trajectories)} "
        f"{type(trajectories[0]).__name__} equal to ours"
    )
    stats = rollout.rollout_stats(trajectories)
    print(f"imitation rollout_stats: return_mean {stats['return_mean']}, len_mean "
          f"{stats['len_mean']}, n_traj {stats['n_traj']}")  # fmt: skip
    try:
        serialize.load(folder / "ours_without_infos.npz")
        print("imitation loaded a file without infos (unexpected)")
    except KeyError as error:
        print(
            f"imitation on a file without infos (our writer before this change): KeyError {error}"
        )
    env = gym.make("CartPole-v1")
    trainer = bc.BC(
        observation_space=env.observation_space,
        action_space=env.action_space,
        demonstrations=rollout.flatten_trajectories(trajectories),
        rng=np.random.default_rng(0),
        batch_size=32,
        custom_logger=logger.configure(str(folder / "bc_log"), format_strs=[]),
    )
    trainer.train(n_batches=20, progress_bar=False)
    actions, _ = trainer.policy.predict(expected["observations"][:8], deterministic=True)
    print(f"imitation BC trained 20 batches on our demonstrations; first actions {actions}")
    indices = np.cumsum([len(t.acts) for t in trajectories])[:-1]
    np.savez_compressed(
        folder / "theirs.npz",
        obs=np.concatenate([t.obs for t in trajectories]),
        acts=np.concatenate([t.acts for t in trajectories]),
        infos=np.concatenate([t.infos for t in trajectories]),
        terminal=np.array([t.terminal for t in trajectories]),
        rews=np.concatenate([t.rews for t in trajectories]),
        indices=indices,
    )
    serialize.save(folder / "theirs_datasets", trajectories)
    print("imitation wrote its npz layout and a datasets directory")


def our_side(python: str) -> int:
    """Write our file, run imitation's side, read imitation's files back."""
    import gymnasium

    from apprenticeship.data.demonstrations import DemonstrationFormatError, save_demonstrations
    from apprenticeship.data.interop import load_imitation_npz, save_imitation_npz
    from apprenticeship.envs.experts import scripted_expert
    from apprenticeship.envs.rollouts import record_demonstrations
    from apprenticeship.experiments.learn_gym import load_demonstrations_file

    demos = record_demonstrations(gymnasium.make("CartPole-v1"),
                                  scripted_expert("cartpole-balance"), 3, seed=0,
                                  max_steps=120)  # fmt: skip
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        save_imitation_npz(demos, folder / "ours_imitation.npz")
        save_imitation_npz(demos, folder / "ours_without_infos.npz", infos=False)
        save_demonstrations(demos.__class__(**{**vars_of(demos), "metadata": {}}),
                            folder / "expected.npz")  # fmt: skip
        print(f"apprenticeship wrote {len(demos)} CartPole episodes ({demos.n_transitions} steps)")
        done = subprocess.run([python, __file__, "--imitation-side", str(folder)], check=False)
        if done.returncode != 0:
            print(f"imitation's side failed (exit {done.returncode})")
            return 1
        back = load_imitation_npz(folder / "theirs.npz")
        same = all(
            (getattr(back, field) == getattr(demos, field)).all()
            for field in ("observations", "actions", "offsets", "terminated", "rewards")
        )
        print(f"apprenticeship read imitation's npz back (infos skipped, never unpickled): "
              f"{'equal' if same else 'DIFFERENT'}")  # fmt: skip
        try:
            load_demonstrations_file(folder / "theirs_datasets")
            print("the datasets directory unexpectedly loaded")
            return 1
        except DemonstrationFormatError as error:
            print(f"imitation's datasets directory is refused: {json.dumps(str(error))}")
        return 0 if same else 1


def vars_of(demos: object) -> dict[str, object]:
    """The dataset's array fields (for a copy without metadata)."""
    fields = ("observations", "actions", "offsets", "terminated", "truncated", "rewards")
    return {field: getattr(demos, field) for field in fields}


def main() -> int:
    """Run the check with imitation's interpreter (or be its side of it); the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--imitation-python",
        default=DEFAULT_PYTHON,
        help=f"the python of imitation's virtualenv ({DEFAULT_PYTHON})",
    )
    parser.add_argument("--imitation-side", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.imitation_side is not None:
        imitation_side(args.imitation_side)
        return 0
    if not Path(args.imitation_python).exists():
        print(f"no python at {args.imitation_python}: make imitation's virtualenv first (see "
              "this script's docstring)")  # fmt: skip
        return 2
    return our_side(args.imitation_python)


if __name__ == "__main__":
    sys.exit(main())
