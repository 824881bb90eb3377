"""``learn --env module:EnvId``: Gymnasium's form for environments a package registers on import."""

from __future__ import annotations

import pytest

from conftest import cli_user_error

one_line_error = cli_user_error


def test_the_module_is_imported_before_the_id_is_checked(
    capsys: pytest.CaptureFixture[str],
) -> None:
    pytest.importorskip("stable_baselines3")
    # the id is found once its module is imported: the run gets as far as the demonstrations
    error = one_line_error(
        capsys,
        ["learn", "--env", "gymnasium.envs.classic_control:CartPole-v1", "--demos", __file__],
    )
    assert "cannot read demonstrations" in error
    error = one_line_error(
        capsys, ["learn", "--env", "no_such_module_x:Foo-v0", "--demos", __file__]
    )
    assert "cannot import 'no_such_module_x'" in error and "install the package" in error
    error = one_line_error(
        capsys, ["learn", "--env", "gymnasium:NoSuchEnv-v0", "--demos", __file__]
    )
    assert "registered Gymnasium environment" in error
