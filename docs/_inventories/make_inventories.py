"""Write the small local intersphinx inventories of docs/_inventories/ (run once; committed).

The build machine has no internet, so ``intersphinx_mapping`` points at these files instead of
the projects' remote ``objects.inv``. Each lists only the targets our pages and docstrings
reference, with the real public URL (relative to the project's base URL in ``conf.py``).
Run: ``python docs/_inventories/make_inventories.py``.
"""

from __future__ import annotations

import zlib
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: project -> (version, [(name, role, uri)]); a uri ending in "$" means "uri + name".
INVENTORIES: dict[str, tuple[str, list[tuple[str, str, str]]]] = {
    "numpy": ("2.3", [
        ("numpy.ndarray", "py:class", "reference/generated/numpy.ndarray.html#$"),
        ("numpy.random.Generator", "py:class", "reference/random/generator.html#$"),
        ("numpy.random.default_rng", "py:function", "reference/random/generator.html#$"),
        ("numpy.typing.ArrayLike", "py:data", "reference/typing.html#$"),
        ("numpy.typing.NDArray", "py:data", "reference/typing.html#$"),
        ("numpy.savez_compressed", "py:function",
         "reference/generated/numpy.savez_compressed.html#$"),
        ("numpy.load", "py:function", "reference/generated/numpy.load.html#$"),
    ]),
    "scipy": ("1.16", [
        ("scipy.sparse.csr_matrix", "py:class",
         "reference/generated/scipy.sparse.csr_matrix.html#$"),
        ("scipy.sparse.csr_array", "py:class", "reference/generated/scipy.sparse.csr_array.html#$"),
        ("scipy.sparse.linalg.splu", "py:function",
         "reference/generated/scipy.sparse.linalg.splu.html#$"),
        ("scipy.optimize.linprog", "py:function",
         "reference/generated/scipy.optimize.linprog.html#$"),
        ("scipy.optimize.minimize", "py:function",
         "reference/generated/scipy.optimize.minimize.html#$"),
    ]),
    "gymnasium": ("1.2", [
        ("gymnasium.Env", "py:class", "api/env/#$"),
        ("gymnasium.Wrapper", "py:class", "api/wrappers/#$"),
        ("gymnasium.make", "py:function", "api/registry/#$"),
        ("gymnasium.register", "py:function", "api/registry/#$"),
        ("gymnasium.spaces.Discrete", "py:class", "api/spaces/fundamental/#$"),
        ("gymnasium.spaces.Box", "py:class", "api/spaces/fundamental/#$"),
        ("gymnasium.utils.env_checker.check_env", "py:function", "api/utils/#$"),
    ]),
    "stable-baselines3": ("2.7", [
        ("stable_baselines3.PPO", "py:class", "modules/ppo.html#stable_baselines3.ppo.PPO"),
        ("stable_baselines3.SAC", "py:class", "modules/sac.html#stable_baselines3.sac.SAC"),
        ("stable_baselines3.DQN", "py:class", "modules/dqn.html#stable_baselines3.dqn.DQN"),
        ("stable_baselines3.common.vec_env.VecNormalize", "py:class", "guide/vec_envs.html#$"),
    ]),
}  # fmt: skip


def write(project: str, version: str, entries: list[tuple[str, str, str]]) -> Path:
    """One inventory in Sphinx's version 2 format (a text header, then zlib-compressed lines)."""
    header = (
        "# Sphinx inventory version 2\n"
        f"# Project: {project}\n"
        f"# Version: {version}\n"
        "# The remainder of this file is compressed using zlib.\n"
    )
    body = "".join(f"{name} {role} 1 {uri} -\n" for name, role, uri in sorted(entries))
    path = HERE / f"{project}.inv"
    path.write_bytes(header.encode() + zlib.compress(body.encode(), 9))
    return path


if __name__ == "__main__":
    for project, (version, entries) in INVENTORIES.items():
        print(write(project, version, entries))
