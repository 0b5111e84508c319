"""What a state estimator costs a run (issue 26; target: at most 1.5x).

The four-cart chain of ``configs/msd_kalman.yaml`` (30 s, dt 1 ms, a white force on
cart 1), simulated twice in turn: the squaring law on the full state, measured with the
same noise on the two actuated carts' positions (disturbances on those sensors), and
the same law on the continuous Kalman filter's estimate from those two sensors (8 more
states in the loop). Also the digital pair (10 ms): the held law on the measured state
against the held law on the discrete Kalman predictor. Times the simulation only
(``runner.run`` on a prepared scenario: the integration and the read-out), medians of
``--repeat N`` (default 5) interleaved pairs.

Run: ``.venv/bin/python benchmarks/bench_estimator.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from common import ROOT, load_probe, paired, report, report_load

BASE = """\
name: bench_{kind}
plant: {{model: mass_spring_damper, carts: 4, actuated_carts: [1, 4]}}
controllers:
  - {{law: squaring, name: law{extra}}}
design: {{Q: {{track: cart1_pos, weight: 1.0e9}}, R: [10.0, 10.0], gamma: 20.0}}
references: {{cart1_pos: {{type: sine}}, cart1_vel: {{type: cosine}}}}
{sensing}
seed: 7
simulation: {{t_final: 30.0, dt: 0.001}}
"""
FORCE = ("  - {name: push, target: input, channel: u1, type: white_noise, intensity: 0.01,"
         " sample_time: 0.01}\n")
FULL = ("disturbances:\n" + FORCE +
        "  - {name: n1, target: sensor, channel: cart1_pos, type: white_noise, "
        "intensity: 1.0e-6, sample_time: 0.01}\n"
        "  - {name: n4, target: sensor, channel: cart4_pos, type: white_noise, "
        "intensity: 1.0e-6, sample_time: 0.01}")
ESTIMATED = ("disturbances:\n" + FORCE + "sensors:\n"
             "  - {state: cart1_pos, noise: {intensity: 1.0e-6, sample_time: 0.01}}\n"
             "  - {state: cart4_pos, noise: {intensity: 1.0e-6, sample_time: 0.01}}")


def _prepared(folder: Path, kind: str, extra: str, sensing: str):
    from smcsq.files.config import load_scenario
    from smcsq.simulation import runner

    path = folder / f"{kind}.yaml"
    path.write_text(BASE.format(kind=kind, extra=extra, sensing=sensing))
    spec = load_scenario(path).spec
    prepared = runner.prepare(spec)
    return lambda: runner.run(spec, prepared)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT / "src"))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        pairs = {
            "continuous": (_prepared(folder, "full", "", FULL),
                           _prepared(folder, "kalman", ", estimator: {type: kalman}",
                                     ESTIMATED)),
            "digital 10 ms": (_prepared(folder, "full_d", ", sample_time: 0.01", FULL),
                              _prepared(folder, "kalman_d", ", sample_time: 0.01, "
                                        "estimator: {type: kalman}", ESTIMATED)),
        }
        probe = load_probe()
        print("state estimator: one 30 s run of the four-cart chain (30,000 steps)")
        for label, (full, estimated) in pairs.items():
            full(), estimated()  # warm the caches
            t_full, t_est = paired([full, estimated], args.repeat)
            ratio = t_est / t_full
            report(f"{label}: full state {t_full:.3f} s, Kalman {t_est:.3f} s",
                   f"{ratio:.2f}x", "<= 1.5x", ratio <= 1.5)
        report_load(probe)


if __name__ == "__main__":
    main()
