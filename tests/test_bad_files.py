"""Malformed files a lab hands the stack — a DBC, fault-rule files — give one line naming the
file, the field and the reason, and exit code 2, before anything starts. (Scenarios, maps,
link and mocap configs have their own tests: test_scenario, test_mapfile, test_link,
test_mocap_cores.)"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import minicity

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets

DBC_OK = Path(__file__).resolve().parent.parent / "schemas" / "vesc.dbc"


def one_line(r: subprocess.CompletedProcess[str]) -> str:
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    return lines[0]


@pytest.mark.parametrize(("text", "needle"), [
    (None, "No such file or directory"),
    ("garbage {{{\n", "not a valid DBC file"),
    # a DBC without our motor-controller frames (only the servo's)
    ('VERSION ""\nBO_ 768 SERVO_CMD: 4 Agent\n SG_ angle : 0|16@1- (0.001,0) [-1|1] "rad" X\n',
     "BO_ VESC_SET_DUTY: frame missing"),
])
@pytest.mark.parametrize("command", [["agent", "--car", "3", "--map", "roundabout"],
                                     ["emulator", "--car", "3"]])
def test_a_bad_dbc_is_one_line_and_nothing_starts(tmp_path, text, needle, command):
    dbc = tmp_path / "lab.dbc"
    if text is not None:
        dbc.write_text(text)
    line = one_line(minicity(*command, env={"MINICITY_DBC": str(dbc)}))
    assert str(dbc) in line and needle in line


def test_the_labs_own_dbc_is_used_when_it_is_complete(tmp_path):
    """A copy of ours under another name passes the check (then the command runs on)."""
    dbc = tmp_path / "copy.dbc"
    dbc.write_text(DBC_OK.read_text())
    code = ("import os; from schemas import canframes as cf; "
            "print(cf.dbc_path(), len(cf.database().messages))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, "MINICITY_DBC": str(dbc)}, timeout=60)
    assert r.returncode == 0 and r.stdout.split() == [str(dbc), "12"], r.stderr


@pytest.mark.parametrize(("rules", "needle"), [
    ('- {key: "minicity/mocap/**", loss: 1.5}\n', "[0].loss: Expected `float` <= 1.0"),
    ('- {key: "minicity/mocap/**", blackouts: [[5, 2]]}\n', "end 2.0 must be after start 5.0"),
    ('- {key: "a//b"}\n', "[0]: key:"),
    ('- {key: "minicity/x", lossy: 0.1}\n', "lossy"),
])
def test_a_bad_fault_rule_file_is_one_line(tmp_path, rules, needle):
    f = tmp_path / "rules.yaml"
    f.write_text(rules)
    line = one_line(minicity("faults", "load", str(f)))
    assert str(f) in line and needle in line
