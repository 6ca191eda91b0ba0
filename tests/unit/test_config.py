"""Strict loading: every bad input names the file, the key and what was expected."""

import os
import resource
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pytest

from asvpilot.config import ConfigError, load_dataclass
from asvpilot.control.factory import NNConfig
from asvpilot.link.codec import SigningKeyError, load_signing_key
from asvpilot_sim.scenario import ScenarioConfig, load_scenario

from ..conftest import SCENARIOS

GOOD = """
name: t
duration: 10.0
trajectory: {type: circle, radius: 5.0, omega: 0.1}
controllers:
  - {type: nn, name: a}
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_scenarios_load(path: Path) -> None:
    cfg = load_scenario(path)
    assert cfg.controllers and cfg.duration > 0


def test_minimal_scenario_gets_defaults(tmp_path: Path) -> None:
    cfg = load_scenario(_write(tmp_path, GOOD))
    assert cfg.control_rate_hz == 100.0 and cfg.plant.parameters == "skjetne2004"
    nn = cfg.controllers[0]
    assert isinstance(nn, NNConfig) and nn.K_c == (8.0, 8.0, 8.0) and nn.robust == "tanh"


D = "duration: 10.0"


@pytest.mark.parametrize(
    ("new", "key", "expected"),
    [
        ("duration: -1.0", "duration", "a number > 0"),
        (D + "\nbogus: 1", "bogus", "unknown key"),
        (D + "\ncontrol_rate_hz: fast", "control_rate_hz", "a number"),
        (D + "\ncontrol_rate_hz: true", "control_rate_hz", "a number"),
        (D + "\nplant: {parameters: titanic}", "plant.parameters", "one of"),
        (D + "\nplant: {mass_scale: -1}", "plant.mass_scale", "> 0"),
        (D + "\nplant: {overrides: {m99: 1}}", "plant.overrides.m99", "known parameter"),
        (D + "\ninitial: {eta: [1, 2]}", "initial.eta", "list of 3"),
        (D + "\nactuator_limits: {tau_max: [8, 4]}", "actuator_limits.tau_max", "list of 3"),
        (
            D + "\nactuator_limits: {tau_max: [8, 4, 2], tau_min: [9, -4, -2]}",
            "actuator_limits",
            "tau_min < tau_max",
        ),
        (D + "\ndisturbance: [{type: hurricane}]", "disturbance[0].type", "one of"),
        (D + "\ncurrent: {velocity_ned: [0.1, 0], period: 0}", "current.period", "> 0"),
        (D + "\nmetrics: {ss_window: [5, 50]}", "", "ss_window"),
        (D + "\ncontrol_rate_hz: .nan", "control_rate_hz", "finite"),
    ],
)
def test_bad_scenarios_name_file_and_key(tmp_path: Path, new: str, key: str, expected: str) -> None:
    path = _write(tmp_path, GOOD.replace(D, new))
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert msg.startswith(str(path))
    assert info.value.key == key
    assert expected in msg


@pytest.mark.parametrize(
    ("ctl", "key", "expected"),
    [
        ("{type: nn, K_c: -1}", "controllers[0].K_c[0]", "> 0"),
        ("{type: nn, k: [1, 2]}", "controllers[0].k", "list of 3"),
        ("{type: nn, Gamma: [1, 2]}", "controllers[0].Gamma", "9 diagonal"),
        ("{type: nn, learning_law: sigma}", "controllers[0]", "sigma > 0"),
        ("{type: nn, eps: 0}", "controllers[0].eps", "> 0"),
        ("{type: nn, robust: fuzzy}", "controllers[0].robust", "one of"),
        ("{type: lqr}", "controllers[0].type", "one of 'nn', 'nn_as_specified', 'pid', 'smc'"),
        ("{type: pid, K_P: [1, 1, -1]}", "controllers[0].K_P[2]", ">= 0"),
        ("{type: smc, nominal: {parameters: nope}}", "controllers[0].nominal.parameters", "one of"),
        ("{type: nn, gains: 3}", "controllers[0].gains", "unknown key"),
    ],
)
def test_bad_controllers(tmp_path: Path, ctl: str, key: str, expected: str) -> None:
    path = _write(tmp_path, GOOD.replace("{type: nn, name: a}", ctl))
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert info.value.key == key
    assert expected in str(info.value)
    assert str(path) in str(info.value)


def test_duplicate_keys_rejected(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD + "duration: 20.0\n")
    with pytest.raises(ConfigError, match="duplicate key 'duration'"):
        load_scenario(path)


def test_missing_file_and_bad_yaml(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="file not found"):
        load_scenario(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match=r"valid YAML \(line 2"):
        load_scenario(_write(tmp_path, "name: x\n  bad: [\n"))


def test_required_key_missing(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        load_scenario(_write(tmp_path, "name: t\nduration: 5\ncontrollers: [{type: nn}]\n"))
    assert info.value.key == "trajectory" and "required" in str(info.value)


def test_gamma_forms() -> None:
    diag = load_dataclass(NNConfig, {"type": "nn", "Gamma": 2}, source="x")
    assert diag.Gamma == (2.0,) * 9
    full = load_dataclass(
        NNConfig,
        {"type": "nn", "Gamma": [[float(i == j) for j in range(9)] for i in range(9)]},
        source="x",
    )
    assert len(full.Gamma) == 9 and full.Gamma[0][0] == 1.0
    with pytest.raises(ConfigError, match="symmetric"):
        bad = [[float(i == j) for j in range(9)] for i in range(9)]
        bad[0][1] = 3.0
        load_dataclass(NNConfig, {"type": "nn", "Gamma": bad}, source="x")


def test_docs_schema_is_current(root: Path) -> None:
    """docs/config.md is generated from the dataclasses: regenerate with tools/gen_docs.py."""
    from tools.gen_docs import render

    assert (root / "docs" / "config.md").read_text() == render()


def test_scenario_config_is_frozen(tmp_path: Path) -> None:
    cfg = load_scenario(_write(tmp_path, GOOD))
    with pytest.raises(AttributeError):
        cfg.duration = 3.0  # type: ignore[misc]
    assert isinstance(cfg, ScenarioConfig)


# ---------------------------------------------------------------- hostile files (issue 10)


def _bomb(levels: int) -> str:
    """The classic "billion laughs" as the value of ``name``: each level refers 9 times to
    the one before, so 9 levels (412 bytes) stand for 9**9 strings once anything walks or
    prints the value (as an error message about the wrong type does)."""
    items = ['&l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels):
        items.append(f"&l{i} [" + ",".join([f"*l{i - 1}"] * 9) + "]")
    return "name: [" + ", ".join(items) + "]\n"


def test_alias_bomb_is_refused_before_expansion(tmp_path: Path) -> None:
    # 6 levels (531,441 leaves) keep this cheap on a loader that expands; 9 levels are the
    # 386-byte, 1.6 GB bomb of the issue (see test_alias_bomb_exits_2_under_a_memory_cap).
    path = _write(tmp_path, _bomb(6) + GOOD.replace("name: t\n", ""))
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert info.value.key == "" and str(info.value).startswith(str(path))
    assert "anchor or alias" in str(info.value) and "line 1, column 8" in str(info.value)


@pytest.mark.parametrize("doc", ["base: &b {x: 1}\nother: *b\n", "a: &x 1\n", "<<: *m\n"])
def test_any_anchor_or_alias_is_refused(tmp_path: Path, doc: str) -> None:
    with pytest.raises(ConfigError, match="anchor or alias"):
        load_scenario(_write(tmp_path, doc))


@pytest.mark.parametrize("depth", [65, 50_000])
def test_deep_nesting_is_a_config_error(tmp_path: Path, depth: int) -> None:
    path = _write(tmp_path, GOOD + "notes: " + "[" * depth + "]" * depth + "\n")
    with pytest.raises(ConfigError, match="nesting deeper than 64 levels") as info:
        load_scenario(path)
    assert str(info.value).startswith(str(path))


def test_deep_block_nesting_is_a_config_error(tmp_path: Path) -> None:
    text = "".join("  " * i + f"k{i}:\n" for i in range(100)) + "  " * 100 + "v: 1\n"
    with pytest.raises(ConfigError, match="nesting deeper than 64 levels"):
        load_scenario(_write(tmp_path, text))


def test_nesting_within_the_limit_still_loads(tmp_path: Path) -> None:
    from asvpilot.config import load_yaml_file

    data = load_yaml_file(_write(tmp_path, "x: " + "[" * 60 + "]" * 60 + "\n"))
    assert isinstance(data["x"], list)


@pytest.mark.parametrize(
    ("ctl", "key"),
    [
        ("{type: nn, K_d: .nan}", "controllers[0].K_d"),
        ("{type: nn, K_d: [1, .nan, 1]}", "controllers[0].K_d[1]"),
        ("{type: nn, K_c: .inf}", "controllers[0].K_c"),
        ("{type: nn, Gamma: -.inf}", "controllers[0].Gamma"),
        ("{type: pid, K_P: [.nan, 1, 1]}", "controllers[0].K_P[0]"),
        ("{type: smc, K: .nan}", "controllers[0].K"),
    ],
)
def test_nan_and_inf_are_refused_where_numbers_are_expected(
    tmp_path: Path, ctl: str, key: str
) -> None:
    path = _write(tmp_path, GOOD.replace("{type: nn, name: a}", ctl))
    with pytest.raises(ConfigError, match="finite") as info:
        load_scenario(path)
    assert info.value.key == key


@pytest.mark.parametrize(
    ("new", "key"),
    [
        (D + "\nactuator_limits: {tau_max: [.inf, 4, 2]}", "actuator_limits.tau_max[0]"),
        (D + "\nplant: {overrides: {m11: .nan}}", "plant.overrides.m11"),
        (D + "\nplant: {overrides: {d11: [1, .inf]}}", "plant.overrides.d11[1]"),
    ],
)
def test_nan_and_inf_are_refused_by_custom_parsers(tmp_path: Path, new: str, key: str) -> None:
    with pytest.raises(ConfigError, match="finite") as info:
        load_scenario(_write(tmp_path, GOOD.replace(D, new)))
    assert info.value.key == key


def test_config_file_size_is_capped(tmp_path: Path) -> None:
    from asvpilot.config import MAX_CONFIG_BYTES

    path = _write(tmp_path, GOOD + "#" * MAX_CONFIG_BYTES + "\n")
    with pytest.raises(ConfigError, match=f"at most {MAX_CONFIG_BYTES} bytes"):
        load_scenario(path)


def test_config_must_be_a_regular_utf8_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="regular YAML file"):
        load_scenario("/dev/zero")
    with pytest.raises(ConfigError, match="regular YAML file"):
        load_scenario(tmp_path)
    latin1 = tmp_path / "latin1.yaml"
    latin1.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(ConfigError, match="UTF-8 text file"):
        load_scenario(latin1)


def _returns_within(fn: Any, seconds: float) -> list[BaseException]:
    """Run ``fn`` in a daemon thread; what it raised, or a TimeoutError if it hung."""
    out: list[BaseException] = []

    def run() -> None:
        try:
            fn()
        except BaseException as exc:
            out.append(exc)

    th = threading.Thread(target=run, daemon=True)
    th.start()
    th.join(seconds)
    return out if not th.is_alive() else [TimeoutError(f"still running after {seconds} s")]


def test_fifo_config_does_not_hang(tmp_path: Path) -> None:
    fifo = tmp_path / "cfg.fifo"
    os.mkfifo(fifo)
    (exc,) = _returns_within(lambda: load_scenario(fifo), 10.0)
    assert isinstance(exc, ConfigError) and "regular YAML file" in str(exc)


# ---------------------------------------------------------------- signing key files


def test_signing_key_forms_and_errors(tmp_path: Path) -> None:
    raw = os.urandom(32)
    (tmp_path / "k.bin").write_bytes(raw)
    (tmp_path / "k.hex").write_text(raw.hex() + "\r\n")
    for p in tmp_path.iterdir():
        p.chmod(0o600)
    assert load_signing_key(tmp_path / "k.bin", warn=_no_warning) == raw
    assert load_signing_key(tmp_path / "k.hex", warn=_no_warning) == raw
    (tmp_path / "k.long").write_bytes(raw * 64)
    with pytest.raises(SigningKeyError) as info:
        load_signing_key(tmp_path / "k.long")
    msg = str(info.value)
    assert msg.startswith(str(tmp_path / "k.long")) and "32 raw bytes or 64 hex digits" in msg
    assert raw.hex() not in msg


def _no_warning(text: str) -> None:
    raise AssertionError(f"unexpected warning: {text}")


@pytest.mark.parametrize("special", ["/dev/zero", "/dev/urandom", "dir"])
def test_signing_key_must_be_a_regular_file(tmp_path: Path, special: str) -> None:
    path = tmp_path if special == "dir" else Path(special)
    (exc,) = _returns_within(lambda: load_signing_key(path), 10.0)
    assert isinstance(exc, SigningKeyError)
    assert str(exc).startswith(str(path)) and "regular file" in str(exc)


def test_signing_key_fifo_does_not_hang(tmp_path: Path) -> None:
    fifo = tmp_path / "key.fifo"
    os.mkfifo(fifo)
    (exc,) = _returns_within(lambda: load_signing_key(fifo), 10.0)
    assert isinstance(exc, SigningKeyError) and "regular file" in str(exc)


@pytest.mark.parametrize(
    ("mode", "warned"), [(0o600, False), (0o400, False), (0o640, True), (0o604, True)]
)
def test_signing_key_readable_by_others_is_warned(tmp_path: Path, mode: int, warned: bool) -> None:
    key = tmp_path / "k.bin"
    key.write_bytes(os.urandom(32))
    key.chmod(mode)
    seen: list[str] = []
    load_signing_key(key, warn=seen.append)
    assert bool(seen) == warned
    if warned:
        assert str(key) in seen[0] and f"{mode:04o}" in seen[0] and "chmod 600" in seen[0]


# ---------------------------------------------------------------- both CLIs exit 2


def _cli_runs(service_cfg: Path, scenario: Path) -> list[tuple[str, Any]]:
    from asvpilot.cli import main as service_main
    from asvpilot_sim.cli import main as sim_main

    return [
        ("asvpilot", lambda: service_main(["--config", str(service_cfg), "--no-dashboard"])),
        ("asvpilot-sim run", lambda: sim_main(["run", str(scenario)])),
        ("asvpilot-sim sitl", lambda: sim_main(["sitl", "--config", str(scenario), "--quiet"])),
    ]


NAN_KD = "{type: nn, name: a, K_d: .nan}"


@pytest.mark.parametrize(
    ("service_text", "scenario_text", "expected"),
    [
        (_bomb(6), _bomb(6), "anchor or alias"),
        ("x: " + "[" * 50_000 + "]" * 50_000 + "\n",) * 2 + ("nesting deeper",),
        (
            "control: {controller: " + NAN_KD + "}\n",
            GOOD.replace("{type: nn, name: a}", NAN_KD),
            "K_d: expected a finite number",
        ),
    ],
    ids=["alias-bomb", "deep-nesting", "nan"],
)
def test_hostile_config_exits_2_from_every_cli(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    service_text: str,
    scenario_text: str,
    expected: str,
) -> None:
    service_cfg = tmp_path / "service.yaml"
    service_cfg.write_text(service_text)
    scenario = _write(tmp_path, scenario_text)
    for name, run in _cli_runs(service_cfg, scenario):
        assert run() == 2, name
        err = " ".join(capsys.readouterr().err.split())  # rich wraps at 80 columns
        assert expected in err and ("service" if name == "asvpilot" else "s.yaml") in err, (
            name,
            err,
        )


def test_bad_signing_key_exits_2_from_every_cli(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from asvpilot.cli import main as service_main
    from asvpilot_sim.cli import main as sim_main

    cfg = tmp_path / "service.yaml"
    cfg.write_text("link: {signing_key_file: /dev/zero}\n")
    assert service_main(["--config", str(cfg), "--no-dashboard", "--duration", "1"]) == 2
    assert "/dev/zero" in capsys.readouterr().err
    assert sim_main(["sitl", "--signing-key", "/dev/zero", "--quiet"]) == 2
    assert "/dev/zero" in capsys.readouterr().err


def test_real_alias_bomb_exits_2_under_a_memory_cap(tmp_path: Path) -> None:
    """The 9-level bomb, in a child capped at 2 GB of address space (a loader that expands
    it, as main did in its error message, dies there with a MemoryError traceback)."""
    path = _write(tmp_path, _bomb(9))
    assert len(path.read_bytes()) < 450

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))

    code = "import sys; from asvpilot_sim.cli import main; sys.exit(main(['run', sys.argv[1]]))"
    proc = subprocess.run(
        [sys.executable, "-c", code, str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=cap,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
    )
    assert proc.returncode == 2, proc.stderr[-500:]
    assert "anchor or alias" in proc.stderr.replace("\n", " ")
