"""The service package never depends on the simulator (a companion computer has no plant)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_asvpilot_sources_do_not_import_the_simulator() -> None:
    offenders = []
    for path in (ROOT / "asvpilot").rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            offenders += [f"{path}: {n}" for n in names if n.split(".")[0] == "asvpilot_sim"]
    assert offenders == []


def test_importing_every_asvpilot_module_loads_no_simulator() -> None:
    code = (
        "import importlib, pkgutil, sys, asvpilot\n"
        "for m in pkgutil.walk_packages(asvpilot.__path__, 'asvpilot.'):\n"
        "    importlib.import_module(m.name)\n"
        "assert not [m for m in sys.modules if m.startswith('asvpilot_sim')], sys.modules\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "ok"
