"""The checkout itself: it runs from any directory, so nothing in it names where it lies."""

from __future__ import annotations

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
