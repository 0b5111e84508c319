"""Cost of transport delays (issue 9): a run with a delay against the same run without.

Paired runs in one process (the machine is shared and noisy), medians reported:
simulation plus metrics of one controller that stays stable with the delay (the
pseudo-inverse law on the cart-3 case with a 20 ms input delay; the Q = 1e3 flight-path
law with 10 ms elevator and 50 ms throttle delays), and the engine alone. Target: a
delayed run costs no more than twice the undelayed one. Prints figures; asserts nothing.

Run: ``make bench`` or ``.venv/bin/python benchmarks/bench_delay.py``.
"""

from __future__ import annotations

import dataclasses
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import smcsq  # noqa: E402, F401  (the one-thread BLAS default before numpy loads)
from common import report  # noqa: E402
from smcsq.files.config import load_scenario  # noqa: E402
from smcsq.files.results import scenario_metrics  # noqa: E402
from smcsq.simulation import runner as simulation  # noqa: E402


def undelayed(spec):
    acts = tuple(dataclasses.replace(a, delay=0.0) for a in spec.actuators)
    return dataclasses.replace(spec, actuators=acts,
                               simulation=dataclasses.replace(spec.simulation, delays=()))


def only(spec, name):
    return dataclasses.replace(spec, controllers=tuple(c for c in spec.controllers
                                                       if c.name == name))


def run_once(spec):
    prepared = simulation.prepare(spec)
    start = time.perf_counter()
    _, trs = simulation.run(spec, prepared)
    scenario_metrics(spec, trs)
    return time.perf_counter() - start, trs


def paired(with_delay, without, repeat=15):
    a, b = [], []
    for _ in range(repeat):
        a.append(run_once(with_delay)[0])
        b.append(run_once(without)[0])
    return statistics.median(a), statistics.median(b)


def main() -> None:
    print("delay cost (medians of paired runs; target: delayed <= 2x undelayed)")
    cases = [("msd_input_delay", "pseudo_inverse", "20 ms on both inputs"),
             ("aircraft_actuator_delay", "squaring_q1e3", "10 ms elevator, 50 ms throttle")]
    for config, controller, what in cases:
        spec = only(load_scenario(ROOT / "configs" / f"{config}.yaml").spec, controller)
        _, trs = run_once(spec)
        assert not trs[controller].diverged
        d, u = paired(spec, undelayed(spec))
        report(f"{config} / {controller} ({what})",
               f"{d / u:.2f}x ({d * 1e3:.1f} / {u * 1e3:.1f} ms)",
               "delayed <= 2x undelayed", d / u <= 2)


if __name__ == "__main__":
    main()
