"""What the failure detector costs a Monte Carlo (issue 26; target: at most 2x).

``configs/aircraft_elevator_failure_detected.yaml`` with one controller, 200
realisations (gust and sensor-noise seeds) through ``smcsq run --monte-carlo 200``:
the ``detected`` controller (Kalman filter, the detector's bank of three filters and
its CUSUM test, the switch on its alarm) against the ``scheduled`` one (the same
Kalman filter and law, switched 0.5 s after the failure). ``--t-final`` shortens the
runs (default 30 s, the config's); medians of ``--repeat N`` (default 1) interleaved
pairs.

The detector's loop is hybrid -- its filters take their measurements every 10 ms by a
sampler and its alarm switches the law at a time no schedule knows -- but its modes
change only where that sampler fires, so a Monte Carlo steps each batch of
realisations together (``engine._SampledBatch``: one block of matrix products between
two samples) where the scheduled loop is linear and integrated by matrix powers.

Run: ``.venv/bin/python benchmarks/bench_detection.py [--repeat N] [--t-final S]``.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from common import ROOT, command, load_probe, paired, report, report_load

SOURCE = ROOT / "configs" / "aircraft_elevator_failure_detected.yaml"
CONTROLLERS = {
    "detected": ("  - law: squaring\n    name: detected\n    estimator: {type: kalman}\n"
                 "    reconfigure: {detect: {false_alarm_rate: 0.01, sample_time: 0.01}, "
                 "auto: true}\n"),
    "scheduled": ("  - law: squaring\n    name: scheduled\n    estimator: {type: kalman}\n"
                  "    reconfigure: {detection_delay: 0.5, auto: true}\n"),
}


def scenario(folder: Path, which: str, t_final: float) -> Path:
    text = SOURCE.read_text()
    start = text.index("\ncontrollers:\n") + len("\ncontrollers:\n")
    end = text.index("\ndesign:\n") + 1
    text = text[:start] + CONTROLLERS[which] + text[end:]
    text = text.replace("name: aircraft_elevator_failure_detected",
                        f"name: bench_{which}").replace("t_final: 30.0", f"t_final: {t_final}")
    if t_final < 30.0:
        text = text.replace("    after_failure: [10.0, 30.0]\n", "").replace(
            "    after_switch: [12.0, 30.0]\n", "")
    path = folder / f"{which}.yaml"
    path.write_text(text)
    return path


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--t-final", type=float, default=30.0)
    parser.add_argument("--realisations", type=int, default=200)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        runs = [command(["-m", "smcsq", "run", str(scenario(folder, which, args.t_final)),
                         "--monte-carlo", str(args.realisations), "--out",
                         str(folder / "out")]) for which in ("scheduled", "detected")]
        probe = load_probe()
        t_sched, t_det = paired(runs, args.repeat)
        ratio = t_det / t_sched
        print(f"failure detector: Monte Carlo of {args.realisations} realisations, "
              f"{args.t_final:g} s each")
        report(f"scheduled {t_sched:.1f} s, detected {t_det:.1f} s", f"{ratio:.2f}x",
               "<= 2x", ratio <= 2.0)
        report_load(probe)


if __name__ == "__main__":
    main()
