"""Shared fixtures: repository paths, the thesis plants and scenario helpers."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest

from smcsq.files.config import load_scenario
from smcsq.models import plants
from smcsq.simulation.scenario import ScenarioSpec

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


def sigint_default() -> None:
    """``preexec_fn`` of a child that a test stops with SIGINT: Ctrl-C as from a terminal.
    A process started in the background by a script (``make ... &``, ``nohup``, a
    mutation run) has SIGINT ignored, and exec keeps it ignored, so such a child would
    never see the test's SIGINT."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def msd():
    return plants.mass_spring_damper()


@pytest.fixture
def aircraft():
    return plants.longitudinal_aircraft("thesis_longitudinal")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under mutation testing (``make mutation``; mutmut names the mutant in
    ``MUTANT_UNDER_TEST`` and stops at the first failure) run cheap test files first, and
    the cheap tests of each file first, so that a killed mutant is found early. Files stay
    contiguous, so module-scoped fixtures are still built once. No effect otherwise."""
    if "__mutmut_" not in os.environ.get("MUTANT_UNDER_TEST", ""):
        return
    stats = Path("mutmut-stats.json")
    if not stats.is_file():
        return
    durations = json.loads(stats.read_text()).get("duration_by_test", {})

    def cost(item: pytest.Item) -> float:
        return durations.get(item.nodeid, durations.get(f"mutants/{item.nodeid}", 60.0))

    per_file: dict[str, float] = {}
    for item in items:
        per_file[item.location[0]] = per_file.get(item.location[0], 0.0) + cost(item)
    items.sort(key=lambda item: (per_file[item.location[0]], item.location[0], cost(item)))


def scenario(name: str) -> ScenarioSpec:
    """The spec of ``configs/<name>.yaml``."""
    return load_scenario(CONFIGS / f"{name}.yaml").spec


def shortened(spec: ScenarioSpec, t_final: float, **changes) -> ScenarioSpec:
    """``spec`` with a shorter horizon (and other field changes)."""
    sim = dataclasses.replace(spec.simulation, t_final=t_final)
    return dataclasses.replace(spec, simulation=sim, **changes)


def random_plant(rng: np.random.Generator, n: int, m: int):
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    return plants.matrix_plant(A, B)


def inside_draws(inspect, draw, seed: int, n: int = 3000, least: int = 200):
    """``(v, key, cells)`` for each of ``n`` random states ``draw(rng)`` that an F-16
    loop's data-range check ``inspect(0.0, v)`` finds inside; at least ``least`` of them."""
    rng = np.random.default_rng(seed)
    found = 0
    for _ in range(n):
        v = draw(rng)
        stop, key, cells = inspect(0.0, v)
        if stop is None:
            found += 1
            yield v, key, cells
    assert found > least, f"only {found} of {n} draws inside the data range"


def assert_rejected(tmp_path: Path, text: str, field: str, message: str,
                    command: str = "run") -> None:
    """A scenario file with ``text`` exits 2 naming ``field`` and ``message``, without a
    traceback and without writing any output."""
    from typer.testing import CliRunner

    from smcsq.cli.commands import app

    path = tmp_path / "bad.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    args = [command, str(path)] + (["--out", str(out)] if command == "run" else [])
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    assert f"field '{field}" in result.output and message in result.output, result.output
    assert "bad.yaml:" in result.output
    assert "Traceback" not in result.output
    assert not out.exists()


def small_yaml(cart: int = 1, t_final: float = 2.0, dt: float = 0.01, *,
               name: str | None = "small",
               controllers: tuple[str, ...] = ("pseudo_inverse", "squaring", "squaring_exact"),
               velocity_reference: bool = True) -> str:
    """A small mass-spring-damper scenario tracking cart ``cart`` (the thesis design:
    weight 1e9, R = 10 I, gamma = 20), as YAML text for CLI tests."""
    lines = ([f"name: {name}"] if name is not None else []) + [
        "plant: {model: mass_spring_damper}",
        f"controllers: [{', '.join(controllers)}]",
        "design:",
        f"  Q: {{track: cart{cart}_pos, weight: 1.0e9}}",
        "  R: [10.0, 10.0]",
        "  gamma: 20.0",
        "references:",
        f"  cart{cart}_pos: {{type: sine}}",
        *([f"  cart{cart}_vel: {{type: cosine}}"] if velocity_reference else []),
        f"simulation: {{t_final: {t_final}, dt: {dt}}}",
    ]
    return "\n".join(lines) + "\n"


@pytest.fixture
def small(tmp_path: Path, request: pytest.FixtureRequest) -> Path:
    """The test module's ``SMALL`` scenario text (default :func:`small_yaml`) written to
    ``tmp_path / "small.yaml"``."""
    path = tmp_path / "small.yaml"
    path.write_text(getattr(request.module, "SMALL", small_yaml()))
    return path
