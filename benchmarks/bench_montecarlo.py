"""Monte Carlo speed (issue 11): ``smcsq run configs/aircraft_gust.yaml --monte-carlo
200 --no-plots``, whole process (200 gust realisations x 2 controllers, 30 s at 1 ms).
Prints the figure beside its target.

Run: ``make bench`` or ``.venv/bin/python benchmarks/bench_montecarlo.py [N]``.
"""

from __future__ import annotations

import sys
import tempfile

from common import command, paired, report


def main() -> None:
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    with tempfile.TemporaryDirectory() as out:
        (wall,) = paired([command(["-m", "smcsq", "run", "configs/aircraft_gust.yaml",
                                   "--monte-carlo", str(count), "--no-plots", "--out",
                                   out])], repeat=3)
    print(f"Monte Carlo, aircraft_gust: {count} realisations x 2 controllers, 30 s at 1 ms")
    report(f"smcsq run --monte-carlo {count} --no-plots (whole process, median of 3)",
           f"{wall:.1f} s", "<= 1.5 s on 2 cores (issue 30; issue 11: <= 5 s)",
           wall <= 1.5 if count == 200 else None)


if __name__ == "__main__":
    main()
