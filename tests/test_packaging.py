"""What a wheel carries, and presets by name: field deployment installs the wheel, not the tree."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from asvpilot import presets
from asvpilot.config import ConfigError

from .conftest import ROOT


def _source_packages() -> set[str]:
    """Every package directory (one with ``__init__.py``) of the two import roots."""
    found = set()
    for top, base in (("asvpilot", ROOT), ("asvpilot_sim", ROOT / "sim")):
        for init in (base / top).rglob("__init__.py"):
            found.add(init.parent.relative_to(base).as_posix())
    return found


@pytest.mark.slow
def test_wheel_has_every_package_and_shipped_config(tmp_path: Path) -> None:
    subprocess.run(
        [sys.executable, "-m", "build", "--wheel", "--outdir", str(tmp_path), str(ROOT)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = tmp_path.glob("asvpilot-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for pkg in _source_packages():
        assert f"{pkg}/__init__.py" in names, f"{pkg} missing from the wheel"
    # a sample of subpackages the old hard-coded list left out
    assert {"asvpilot/link/__init__.py", "asvpilot/service/__init__.py"} <= names
    assert "asvpilot_sim/sitl/__init__.py" in names
    for cfg in (ROOT / "config").rglob("*"):
        if cfg.suffix in (".yaml", ".service", ".parm"):
            rel = cfg.relative_to(ROOT / "config").as_posix()
            assert f"asvpilot/data/{rel}" in names, f"config/{rel} missing from the wheel"
    meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
    text = zipfile.ZipFile(wheel).read(meta).decode()
    assert "License-Expression: MIT" in text


def test_every_shipped_scenario_resolves_by_name_and_loads() -> None:
    from asvpilot_sim.scenario import load_scenario

    names = presets.names("scenarios")
    assert {"realistic-circle", "demo-circle", "paper-circle"} <= set(names)
    for name in names:
        path = presets.resolve(name, "scenarios", option="scenario")
        assert path == ROOT / "config" / "scenarios" / f"{name}.yaml"
        assert load_scenario(path).name  # strict load succeeds
    assert presets.resolve("service", "service", option="--config").name == "service.yaml"


def test_a_path_wins_over_a_preset_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    own = tmp_path / "realistic-circle.yaml"
    own.write_text("name: mine\n")
    assert presets.resolve("realistic-circle.yaml", "scenarios", option="scenario") == Path(
        "realistic-circle.yaml"
    )


def test_unknown_preset_names_the_option_and_lists_the_choices() -> None:
    with pytest.raises(ConfigError) as info:
        presets.resolve("no-such-boat", "scenarios", option="scenario")
    msg = str(info.value)
    assert msg.startswith("no-such-boat: scenario: expected an existing YAML file or a shipped")
    assert "realistic-circle" in msg


def _sim(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """``asvpilot-sim ARGS`` run from ``cwd`` (not the source tree), without PYTHONPATH."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run(
        [sys.executable, "-m", "asvpilot_sim.cli", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_run_by_preset_name_from_another_directory(tmp_path: Path) -> None:
    proc = _sim(
        tmp_path,
        "run",
        "realistic-circle",
        "--only",
        "nn",
        "--duration",
        "2",
        "--quiet",
        "--out",
        "out",
    )
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "out" / "nn.csv").is_file()
    assert (tmp_path / "out" / "metrics.json").is_file()


def test_unknown_preset_on_the_command_line_is_exit_2(tmp_path: Path) -> None:
    proc = _sim(tmp_path, "run", "no-such-boat")
    assert proc.returncode == 2
    assert "no-such-boat: scenario: expected" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_presets_dir_holds_the_field_deployment_files(tmp_path: Path) -> None:
    proc = _sim(tmp_path, "presets", "--dir")
    assert proc.returncode == 0, proc.stderr
    folder = Path(proc.stdout.strip())
    assert (folder / "service-serial.yaml").is_file()
    assert (folder / "asvpilot.service").is_file()
    assert (folder / "ardupilot-rover-boat.parm").is_file()  # docs/ardupilot.md
