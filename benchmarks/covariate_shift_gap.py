"""How far the perturbation moves the expert's own ``mu`` from the nominal ``mu_E``.

``python benchmarks/covariate_shift_gap.py [--tasks mountaincar-noisy acrobot-noisy]
[--seeds 0 1 2] [--episodes 30]``

For each ``-noisy`` task of ``bench_deep.py`` and seed: ``mu_E`` from the benchmark's 5 nominal
demonstrations (with its per-feature standard error), the scripted expert's ``mu`` in the
perturbed environment (``--episodes`` episodes on the evaluation reset seeds), and the
distance between them. Projection matches the nominal ``mu_E``; where the expert itself is
far from it under the perturbation, no policy's margin can close, and the margins of the
table's noisy rows are measured against that gap. Written to
``--out/diagnostics/covariate-shift-gap.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> None:
    """Parse the command line, run every task and seed and print the gap table."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["mountaincar-noisy", "acrobot-noisy"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--out", type=Path, default=HERE / "results" / "deep")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(HERE))
    import numpy as np

    import apprenticeship as ap
    import bench_deep
    from apprenticeship.envs.rollouts import record_demonstrations

    tasks = bench_deep.make_tasks()
    stored: dict[str, dict[str, dict[str, object]]] = {}
    for name in args.tasks:
        task = tasks[name]
        for seed in args.seeds:
            demos = bench_deep.demonstrations(task, 5, seed)
            mu_expert = ap.empirical_feature_expectations(demos, task.features, task.gamma)
            env = task.make()
            try:
                start = bench_deep.Settings.evaluation_seed(seed)
                perturbed = record_demonstrations(env, task.expert, args.episodes, seed=start)
            finally:
                env.close()
            mu_perturbed = ap.empirical_feature_expectations(perturbed, task.features, task.gamma)
            gap = float(np.linalg.norm(mu_expert - mu_perturbed))
            stored.setdefault(name, {})[str(seed)] = {
                "mu_expert_nominal": mu_expert.tolist(),
                "mu_expert_nominal_standard_error": (
                    bench_deep.expert_feature_standard_error(demos, task).tolist()  # type: ignore[union-attr]
                ),
                "mu_expert_perturbed": mu_perturbed.tolist(),
                "gap": gap,
            }
            print(f"{name} seed {seed}: ||mu_E - mu_expert, perturbed|| = {gap:.2f}", flush=True)
    out = args.out / "diagnostics"
    out.mkdir(parents=True, exist_ok=True)
    (out / "covariate-shift-gap.json").write_text(json.dumps(stored, indent=1))


if __name__ == "__main__":
    main()
