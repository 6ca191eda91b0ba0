"""Package discovery for asvpilot (everything else is in pyproject.toml).

setup.py exists for one reason: the shipped configuration lives in ``config/`` at the top of the
repository and must go into the wheel as package data ``asvpilot/data/`` (presets by name from
any directory), which pyproject's declarative form cannot map while also discovering packages.
Code packages are discovered, never listed, so a new subpackage cannot be left out of a wheel.
"""

from pathlib import Path

from setuptools import find_packages, setup

ROOT = Path(__file__).resolve().parent
CONFIG = ROOT / "config"
DATA_PATTERNS = ["*.yaml", "*.service", "*.parm"]

data_dirs = sorted(p for p in [CONFIG, *CONFIG.rglob("*")] if p.is_dir())
data_packages = {
    ".".join(["asvpilot", "data", *p.relative_to(CONFIG).parts]): p.relative_to(ROOT).as_posix()
    for p in data_dirs
}

setup(
    packages=[
        *find_packages(include=["asvpilot", "asvpilot.*"]),
        *find_packages("sim", include=["asvpilot_sim", "asvpilot_sim.*"]),
        *data_packages,
    ],
    package_dir={"asvpilot_sim": "sim/asvpilot_sim", **data_packages},
    package_data={
        "asvpilot": ["py.typed"],
        "asvpilot_sim": ["py.typed"],
        **{name: DATA_PATTERNS for name in data_packages},
    },
)
