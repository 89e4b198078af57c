"""`minicity compare` refuses what is not two runs of one scenario under its two controllers,
in one line (the comparison itself: test_sim_vs_hil.py, on the corridor's runs)."""

from __future__ import annotations

import json

import pytest

from lab.cli import main


def _run(d, scenario: str, controller: str, log: bool = True) -> str:
    d.mkdir()
    (d / "results.json").write_text(json.dumps({"scenario": scenario, "controller": controller,
                                                "vehicles": []}))
    if log:
        (d / "run.mcap").write_bytes(b"")
    return str(d)


@pytest.mark.parametrize(("opt", "base", "needle"), [
    (("corridor", "optimal"), ("corridor", "optimal"), "controller: optimal, expected baseline"),
    (("corridor", "optimal"), ("merge", "baseline"), "another scenario (corridor vs merge)"),
    (("corridor", "optimal"), None, "results.json: not a run's results"),
])
def test_what_is_not_a_pair_of_runs_is_one_line_and_exit_2(tmp_path, capsys, opt, base,
                                                           needle):
    a = _run(tmp_path / "a", *opt)
    b = _run(tmp_path / "b", *base) if base else str(tmp_path / "nothing")
    assert main(["compare", a, b, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_a_path_no_car_drives_is_refused(tmp_path, capsys):
    a = _run(tmp_path / "a", "corridor", "optimal")
    b = _run(tmp_path / "b", "corridor", "baseline")
    assert main(["compare", a, b, "--out", str(tmp_path / "o"), "--path", "Q"]) == 2
    err = capsys.readouterr().err
    assert "--path: no car of corridor drives 'Q'" in err, err


def test_a_directory_of_several_runs_is_refused(tmp_path, capsys):
    """Its log holds every run: one car's tracks would run into each other."""
    a = _run(tmp_path / "a", "corridor", "optimal")
    b = _run(tmp_path / "b", "corridor", "baseline")
    res = json.loads((tmp_path / "b" / "results.json").read_text())
    (tmp_path / "b" / "results.json").write_text(json.dumps({**res, "seeds": [1, 2, 3]}))
    assert main(["compare", a, b, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "seeds: 3 runs; compare takes one run each" in err[0], err
