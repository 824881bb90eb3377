"""One spelling and one meaning per concept on the command line: algorithm names, eps, seeds."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

import apprenticeship as ap
from apprenticeship.cli import build_parser, main


def csv_without_timings(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return [{k: v for k, v in row.items() if k != "seconds"} for row in csv.DictReader(handle)]


def test_compare_takes_max_margin_with_a_hyphen_or_an_underscore(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    common = ["compare", "--tasks", "frozenlake", "--demonstrations", "4", "--seeds", "1",
              "--executor", "serial"]  # fmt: skip
    for spelling in ("max-margin", "max_margin"):
        out = tmp_path / spelling
        assert main([*common, "--algorithms", spelling, "expert", "--out", str(out)]) == 0
    capsys.readouterr()
    hyphen, underscore = tmp_path / "max-margin", tmp_path / "max_margin"
    rows = csv_without_timings(hyphen / "compare.csv")
    assert [row["algorithm"] for row in rows] == ["expert", "max_margin"]  # the CSV's spelling
    assert rows == csv_without_timings(underscore / "compare.csv")
    keys = [json.loads(line)["key"] for line in (hyphen / "cells.jsonl").read_text().splitlines()]
    assert sorted(keys) == sorted(
        json.loads(line)["key"] for line in (underscore / "cells.jsonl").read_text().splitlines()
    )


def test_compare_parses_every_algorithm_in_both_spellings() -> None:
    parser = build_parser()
    hyphens = parser.parse_args(["compare", "--algorithms", "max-margin", "deep-maxent",
                                 "param-stochastic", "param-majority", "mwal"])  # fmt: skip
    underscores = parser.parse_args(["compare", "--algorithms", "max_margin", "deep_maxent",
                                     "param_stochastic", "param_majority", "mwal"])  # fmt: skip
    assert hyphens.algorithms == underscores.algorithms


def test_learn_algorithm_takes_both_spellings() -> None:
    parser = build_parser()
    assert parser.parse_args(["learn", "--algorithm", "max_margin"]).algorithm == "max-margin"
    assert parser.parse_args(["learn", "--algorithm", "max-margin"]).algorithm == "max-margin"


def test_learn_eps_is_a_deprecated_alias_of_scaled_eps(
    capsys: pytest.CaptureFixture[str],
) -> None:
    parser = build_parser()
    assert vars(parser.parse_args(["learn", "--eps", "0.002"])) == vars(
        parser.parse_args(["learn", "--scaled-eps", "0.002"])
    )
    assert "--eps is deprecated, use --scaled-eps" in capsys.readouterr().err
    assert parser.parse_args(["learn"]).scaled_eps == 0.01
    common = ["learn", "--size", "16", "--macrocell", "4", "-m", "10", "--max-iterations", "3",
              "--json"]  # fmt: skip
    summaries = []
    for flag in ("--eps", "--scaled-eps"):
        assert main([*common, flag, "0.002"]) == 0
        summary = json.loads(capsys.readouterr().out)
        summary.pop("seconds")
        summaries.append(summary)
    assert summaries[0] == summaries[1]


def test_learn_help_documents_scaled_eps_only(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["learn", "--help"])
    assert exit_info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())  # without argparse's line breaks
    assert "--scaled-eps" in text and "(1 - gamma)-scaled" in text
    assert "--eps" not in text


def test_bounds_takes_eps_in_units_of_mu_or_scaled(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bounds", "--features", "64", "--gamma", "0.9", "--scaled-eps", "0.05",
                 "--json"]) == 0  # fmt: skip
    scaled = json.loads(capsys.readouterr().out)
    assert scaled == ap.bounds(64, 0.9, 0.05 / (1 - 0.9), 0.05).__dict__
    for extra in ([], ["--eps", "1", "--scaled-eps", "0.01"]):
        with pytest.raises(SystemExit) as exit_info:
            main(["bounds", "--features", "64", "--gamma", "0.9", *extra])
        assert exit_info.value.code == 2
        assert "--eps" in capsys.readouterr().err


@pytest.mark.parametrize(
    "command",
    [["gridworld"], ["learn"], ["reproduce", "gridworld"], ["reproduce", "highway"], ["compare"]],
)
@pytest.mark.parametrize("value", ["-1", "two"])
def test_a_bad_seed_exits_2_naming_the_flag(
    command: list[str], value: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main([*command, "--seed", value])
    assert exit_info.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert "argument --seed: must be a non-negative integer" in error
    assert "Traceback" not in error


def test_compare_seed_sets_the_first_seed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["compare", "--tasks", "frozenlake", "--algorithms", "expert", "--demonstrations",
                 "4", "--seeds", "2", "--seed", "5", "--executor", "serial", "--out",
                 str(tmp_path)]) == 0  # fmt: skip
    capsys.readouterr()
    assert [row["seed"] for row in csv_without_timings(tmp_path / "compare.csv")] == ["5", "6"]
