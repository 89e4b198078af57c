"""The checkout itself: it runs from any directory, so nothing in it names where it lies."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TEXT = {".py", ".yaml", ".yml", ".toml", ".cfg", ".ini", ".json", ".sh"}
SKIP = {".git", ".venv", "out", "__pycache__", ".pytest_cache", ".ruff_cache", ".hypothesis",
        "build"}
TOP = "|".join(re.escape(p.name) for p in ROOT.iterdir() if p.is_dir()
               and not p.name.startswith(".") and p.name not in SKIP)
# an absolute path into a checkout: /…/.venv/…, or /…/<one of this checkout's folders>/…
CHECKOUT_PATH = re.compile(rf"(?<![\w.:/-])/(?:[\w.-]+/)+(?:\.venv|{TOP})/[\w.-]")


def _files() -> list[Path]:
    out = []
    for path in ROOT.rglob("*"):
        if any(part in SKIP or part.endswith(".egg-info") for part in path.relative_to(ROOT).parts):
            continue
        if path.is_file() and (path.suffix in TEXT or path.name in {"Makefile", "run"}):
            out.append(path)
    return out


def test_the_walk_sees_the_code():
    names = {p.relative_to(ROOT).as_posix() for p in _files()}
    assert {"Makefile", ".ci/run", "pyproject.toml", "tests/helpers.py"} <= names
    assert not CHECKOUT_PATH.search('x = "tests/helpers.py", "/usr/lib/python3/os.py"')
    for parts in (["work", "main", ".venv", "bin", "minicity"],  # (joined: this file passes)
                  ["home", "lab", "minicity", "tests", "data", "x.mcap"]):
        assert CHECKOUT_PATH.search('X = "/' + "/".join(parts) + '"')


def test_no_file_names_an_absolute_path_of_a_checkout():
    here = str(ROOT)
    found = []
    for path in _files():
        for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if here in line or CHECKOUT_PATH.search(line):
                found.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not found, "\n".join(found)


# --- layers: orchestration → process packages → runtime and schemas ----------------------
PROCESS = {"mainframe", "vehicle_agent", "drones", "mocap_bridge", "driver_station"}
LAYERS = {  # package → the first-party packages it must not import
    "schemas": {"minicity", "lab", *PROCESS},
    "minicity": {"lab", *PROCESS},
    **{p: {"lab"} for p in PROCESS},
}
FIRST_PARTY = {"schemas", "minicity", "lab", *PROCESS}


def _modules(path: Path) -> set[str]:
    """The modules a module imports, anywhere in it (lazy imports too)."""
    tree = ast.parse(path.read_text(), str(path))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            out |= {node.module, *(f"{node.module}.{a.name}" for a in node.names)}
    return out


def _imports(path: Path) -> set[str]:
    """The first-party packages a module imports."""
    return {m.split(".")[0] for m in _modules(path)} & FIRST_PARTY


def test_imports_run_one_way():
    wrong = []
    for package, banned in LAYERS.items():
        for path in sorted((ROOT / package).rglob("*.py")):
            for imported in sorted(_imports(path) & banned):
                wrong.append(f"{path.relative_to(ROOT)} imports {imported}")
    assert not wrong, "\n".join(wrong)


def test_the_aerial_agent_takes_nothing_from_the_drone_emulator():
    """It flies a real autopilot too: flight modes, frames and MAVLink are shared, apart."""
    wrong = [f"{path.relative_to(ROOT)} imports {m}"
             for path in sorted((ROOT / "drones" / "agent").rglob("*.py"))
             for m in sorted(_modules(path)) if m.startswith("drones.emulator")]
    assert not wrong, "\n".join(wrong)
