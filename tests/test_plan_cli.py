"""`minicity plan` as a subprocess: the JSONL contract of issue 3."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from mainframe.feasibility import Limits
from mainframe.planning import LateralConstraint, Plan, PlanRequest, RearConstraint, plan
from mainframe.safety import Safety
from mainframe.trajectory import Trajectory

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets

MINICITY = str(Path(sys.executable).parent / "minicity")
LIMITS = {"vmin": 0.15, "vmax": 0.5, "umin": -0.45, "umax": 0.45}
SAFETY = {"gamma": 0.07, "rho": 1.0}
REAR = {"traj": {"t0": 9.0, "tf": 21.4, "a": -0.0012, "b": 0.022, "c": 0.4, "d": 0.0},
        "length": 0.1}  # fmt: skip
LATERAL = {"traj": {"t0": 8.0, "tf": 20.4, "a": 0.0, "b": 0.01, "c": 0.3, "d": 0.0},
           "p_i": 2.2047, "p_j": 4.6835}  # fmt: skip
GOOD = {"id": "c17", "S": 5.3, "v0": 0.4, "t0": 12.0, "limits": LIMITS, "safety": SAFETY,
        "rear": [REAR], "lateral": [LATERAL]}  # fmt: skip
PLAN_KEYS = ["id", "feasible", "tf", "T", "a", "b", "c", "d", "compute_us"]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([MINICITY, "plan", *args], capture_output=True, text=True, timeout=60)


def _answers(tmp_path: Path, lines: list[str]) -> list[dict[str, Any]]:
    src, out = tmp_path / "in.jsonl", tmp_path / "out.jsonl"
    src.write_text("\n".join(lines) + "\n")
    done = _run("--requests", str(src), "--out", str(out))
    assert done.returncode == 0, done.stderr
    return [json.loads(line) for line in out.read_text().splitlines()]


def test_good_infeasible_and_malformed_lines(tmp_path: Path):
    slow = {**GOOD, "id": "slow", "v0": 0.1}  # below vmin: no plan
    wrong_type = {**GOOD, "id": "wrong-type", "S": "5.3"}
    missing = {k: v for k, v in GOOD.items() if k != "S"} | {"id": "missing"}
    unknown = {**GOOD, "id": "typo", "laterals": [LATERAL]}
    beyond = {**GOOD, "id": "beyond", "lateral": [{**LATERAL, "p_j": 9.0}]}
    merged = {**GOOD, "id": "merged", "lateral": [], "merge": [{**LATERAL, "length": 0.1}]}
    # A human car may hold the point 3 m in from t0+4 s to t0+6 s: pass after it, arriving later.
    held = {**GOOD, "id": "held", "reserved": [{"p_i": 3.0, "t_from": 16.0, "t_to": 18.0}]}
    inverted = {**GOOD, "id": "inverted", "reserved": [{"p_i": 3.0, "t_from": 32.0, "t_to": 18.0}]}
    requests = [GOOD, slow, '{"id": "broken", "S": 5.', wrong_type, "", missing, unknown, beyond,
                merged, held, inverted]  # fmt: skip
    lines = [r if isinstance(r, str) else json.dumps(r) for r in requests]
    good, infeasible, broken, typed, absent, typo, far, merge, late, bad = _answers(tmp_path, lines)

    assert list(good) == PLAN_KEYS
    assert good["id"] == "c17" and good["feasible"] is True
    assert good["tf"] == pytest.approx(12.0 + good["T"])
    assert good["compute_us"] > 0
    in_process = plan(
        PlanRequest(
            5.3, 0.4, 12.0, Limits(**LIMITS), Safety(**SAFETY),
            rear=(RearConstraint(Trajectory(**REAR["traj"]), 0.1),),
            lateral=(LateralConstraint(Trajectory(**LATERAL["traj"]), 2.2047, 4.6835),),
        )
    )  # fmt: skip
    assert isinstance(in_process, Plan)
    traj = in_process.trajectory
    assert [good[k] for k in "abcd"] == [traj.a, traj.b, traj.c, traj.d]
    assert good["T"] == in_process.T

    assert list(infeasible) == ["id", "feasible", "reason"]
    assert infeasible["id"] == "slow" and infeasible["feasible"] is False
    assert "vmin" in infeasible["reason"]

    assert list(broken) == ["id", "error"] and broken["id"] is None
    assert broken["error"].startswith("line 3:")
    assert typed == {"id": "wrong-type", "error": typed["error"]} and "$.S" in typed["error"]
    assert absent["id"] == "missing" and "`S`" in absent["error"]
    assert typo["id"] == "typo" and "laterals" in typo["error"]
    assert far["id"] == "beyond" and "$.lateral[0]: p_j" in far["error"]
    assert merge["id"] == "merged" and merge["feasible"] is True
    assert late["id"] == "held" and late["feasible"] is True and late["T"] > good["T"]
    assert bad["id"] == "inverted" and "$.reserved[0]: t_from, t_to" in bad["error"]


def test_missing_input_file_is_one_line_and_exit_code_2(tmp_path: Path):
    missing = tmp_path / "nope.jsonl"
    done = _run("--requests", str(missing), "--out", str(tmp_path / "out.jsonl"))
    assert done.returncode == 2
    assert done.stdout == ""
    assert len(done.stderr.splitlines()) == 1
    assert str(missing) in done.stderr
    assert not (tmp_path / "out.jsonl").exists()
