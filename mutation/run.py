"""Mutation testing of smcsq's numerical modules (``make mutation``) and its summary.

mutmut 3 (configured in ``pyproject.toml`` under ``[tool.mutmut]``: the modules are its
``only_mutate`` line) copies ``src/`` into ``mutants/``, compiles every mutant of every
function behind a trampoline, records which tests reach each function, then runs, for each
mutant, only those tests (stopping at the first failure). This script runs it on the
configured modules -- for the files in :data:`PARTIAL` only on the named functions -- and
writes ``mutation/summary.md``: the score per module, every survivor with its diff, and the
mutants judged equivalent (``mutation/equivalent.toml``, each with its reason and the
mutated text, so a claim that no longer matches the code is reported as stale).

Usage::

    python mutation/run.py                 # fresh full run, then the summary
    python mutation/run.py --reuse NAME... # rerun some mutants on the existing mutants/
    python mutation/run.py --summary-only  # rewrite the summary from mutants/
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import shutil
import subprocess
import sys
import tomllib
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUMMARY = ROOT / "mutation" / "summary.md"
EQUIVALENT = ROOT / "mutation" / "equivalent.toml"

# Files of which only some functions are under mutation testing: simulation.py's other
# functions drive the closed loop and the engine (being rewritten); sweep.py's other
# functions are file handling and validation, not numerics.
PARTIAL: dict[str, tuple[str, ...]] = {
    "src/smcsq/simulation.py": ("realisation_seeds", "exogenous_inputs"),
    "src/smcsq/config/sweep.py": ("point_id", "point_name", "_fmt_value", "set_path"),
}
# Code in which no (non-equivalent) mutant may survive: the laws, T, the feed-forward,
# the seed derivation and the point IDs.
CRITICAL: tuple[str, ...] = (
    "smcsq.controllers.x_lqr_gain", "smcsq.controllers.x_squaring_matrix",
    "smcsq.controllers.x__inverse_law", "smcsq.controllers.x_design_laws",
    "smcsq.controllers.xǁPseudoInverseǁbuild", "smcsq.controllers.xǁSquaringǁbuild",
    "smcsq.controllers.xǁSquaringExactǁbuild", "smcsq.controllers.xǁLQRTrackerǁbuild",
    "smcsq.simulation.x_realisation_seeds", "smcsq.simulation.x_exogenous_inputs",
    "smcsq.config.sweep.x_point_id", "smcsq.config.sweep.x_point_name",
    "smcsq.config.sweep.x__fmt_value",
)
KILLED = {"killed", "timeout", "caught by type check", "segfault"}


def mutmut_config() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]


def module_name(path: str) -> str:
    return path.removeprefix("src/").removesuffix(".py").replace("/", ".")


def mangled(module: str, function: str) -> str:
    """mutmut's key of a function: ``module.x_f`` or ``module.xǁClassǁmethod``."""
    if "." in function:
        cls, meth = function.split(".", 1)
        return f"{module}.xǁ{cls}ǁ{meth}"
    return f"{module}.x_{function}"


def selected() -> list[str]:
    """Glob patterns of the mutants under test (mutmut's mutant names)."""
    patterns = []
    for path in mutmut_config()["only_mutate"]:
        module = module_name(path)
        if path in PARTIAL:
            patterns += [f"{mangled(module, f)}__mutmut_*" for f in PARTIAL[path]]
        else:
            patterns.append(f"{module}.*")
    return patterns


def run(names: list[str], max_children: int, fresh: bool) -> int:
    if fresh:
        shutil.rmtree(ROOT / "mutants", ignore_errors=True)
    log = ROOT / "mutants.log"
    cmd = [str(Path(sys.executable).parent / "mutmut"), "run", "--max-children",
           str(max_children), *names]
    print("running", " ".join(cmd[1:3]), f"({len(names)} patterns); progress in {log.name}",
          flush=True)
    with log.open("w") as out:
        return subprocess.call(cmd, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT)


def results() -> dict[str, str]:
    """Status of every selected mutant, from mutmut's result files."""
    from fnmatch import fnmatch

    from mutmut.stats import status_by_exit_code

    patterns = selected()
    out: dict[str, str] = {}
    for meta in sorted((ROOT / "mutants" / "src").rglob("*.py.meta")):
        codes = json.loads(meta.read_text())["exit_code_by_key"]
        for name, code in codes.items():
            if any(fnmatch(name, p) for p in patterns):
                out[name] = status_by_exit_code[code]
    return out


def diff_of(name: str) -> str:
    import os

    from mutmut.mutation.diff_apply import get_diff_for_mutant

    module = name.partition(".x")[0]
    path = "src/" + module.replace(".", "/") + ".py"
    cwd = Path.cwd()
    os.chdir(ROOT)
    try:
        return get_diff_for_mutant(name, path=path)
    finally:
        os.chdir(cwd)


def changed_lines(diff: str) -> tuple[list[str], list[str]]:
    body = diff.splitlines()[2:]
    removed = [line[1:].strip() for line in body if line.startswith("-")]
    added = [line[1:].strip() for line in body if line.startswith("+")]
    return removed, added


def function_of(name: str) -> str:
    return name.rsplit("__mutmut_", 1)[0]


def summarise(status: dict[str, str]) -> str:
    claims = tomllib.loads(EQUIVALENT.read_text()) if EQUIVALENT.is_file() else {}
    survivors = sorted(n for n, s in status.items() if s not in KILLED and s != "not checked")
    equivalent, stale, real = {}, [], []
    diffs = {n: diff_of(n) for n in survivors}
    for name in survivors:
        claim = claims.get(name)
        added = changed_lines(diffs[name])[1]
        if claim is not None and claim["mutated"].strip() in added:
            equivalent[name] = claim["reason"]
        else:
            if claim is not None:
                stale.append(name)
            real.append(name)
    unused = sorted(set(claims) - set(survivors))

    def module_of(name: str) -> str:
        return name.partition(".x")[0]

    modules = sorted({module_of(n) for n in status})
    rows = []
    total = Counter()
    for module in modules:
        names = [n for n in status if module_of(n) == module and status[n] != "not checked"]
        unrun = sum(module_of(n) == module and status[n] == "not checked" for n in status)
        killed = sum(status[n] in KILLED for n in names)
        eq = sum(n in equivalent for n in names)
        survived = sum(n in real for n in names)
        score = f"{100 * killed / (len(names) - eq):.1f} %" if len(names) > eq else "-"
        rows.append(f"| `{module}` | {len(names)} | {killed} | {eq} | {survived} | "
                    f"{score} | {unrun} |")
        total.update(mutants=len(names), killed=killed, eq=eq, survived=survived, unrun=unrun)
    score = total["killed"] / max(1, total["mutants"] - total["eq"])
    critical = [n for n in real if function_of(n) in CRITICAL]
    cfg = mutmut_config()
    import mutmut

    lines = [
        "# Mutation testing: summary",
        "",
        f"Written by `make mutation` (`mutation/run.py`, mutmut {mutmut.__version__}) on "
        f"{dt.date.today().isoformat()}. Do not edit by hand; equivalent mutants are "
        "declared in `mutation/equivalent.toml`.",
        "",
        "Mutated: " + ", ".join(f"`{p}`" + (f" (only {', '.join(PARTIAL[p])})"
                                             if p in PARTIAL else "")
                                for p in cfg["only_mutate"]) + ".",
        "Tests: `pytest " + " ".join(cfg["pytest_add_cli_args_test_selection"]) + "` (the "
        "default suite without the golden-file comparison); for each mutant mutmut runs the "
        "tests that reach the mutated function. Score = killed / (mutants - equivalent); "
        "a timeout counts as killed.",
        "",
        *([f"**Incomplete run: {total['unrun']} of {total['unrun'] + total['mutants']} "
           "selected mutants were not run; the scores cover only the mutants that were.**",
           ""] if total["unrun"] else []),
        "| module | mutants | killed | equivalent | survived | score | not run |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
        *rows,
        f"| **all** | {total['mutants']} | {total['killed']} | {total['eq']} | "
        f"{total['survived']} | **{100 * score:.1f} %** | {total['unrun']} |",
        "",
        f"Survivors in the law, T, feed-forward, seed and point-ID code: **{len(critical)}**"
        + (": " + ", ".join(f"`{n}`" for n in critical) if critical else "") + ".",
        "",
    ]
    if stale or unused:
        lines += ["## Stale equivalence claims", ""]
        lines += [f"* `{n}`: the mutated text no longer matches; re-examine it" for n in stale]
        lines += [f"* `{n}`: no longer a survivor (killed or gone); remove the claim"
                  for n in unused]
        lines.append("")
    lines += ["## Survivors", ""]
    if not real:
        lines += ["None.", ""]
    for name in real:
        lines += [f"### `{name}`", "", "```diff", *diffs[name].splitlines()[2:], "```", ""]
    lines += ["## Equivalent mutants", ""]
    if not equivalent:
        lines += ["None.", ""]
    for name, reason in equivalent.items():
        removed, added = changed_lines(diffs[name])
        change = "; ".join(f"`{a}` -> `{b}`" for a, b in zip(removed, added, strict=False))
        lines += [f"* `{name}`: {change}. {reason.strip()}"]
    lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="mutant names or globs (default: all)")
    parser.add_argument("--max-children", type=int, default=2)
    parser.add_argument("--reuse", action="store_true",
                        help="keep mutants/ (results and test stats) from the last run")
    parser.add_argument("--summary-only", action="store_true")
    args = parser.parse_args(argv)
    if not args.summary_only:
        code = run(args.names or selected(), args.max_children, fresh=not args.reuse)
        if code != 0:
            print(f"mutmut exited with {code}; see mutants.log", file=sys.stderr)
            return code
    status = results()
    SUMMARY.write_text(summarise(status))
    counts = Counter(status.values())
    print(f"{len(status)} mutants: " + ", ".join(f"{v} {k}" for k, v in counts.items()))
    print(f"wrote {SUMMARY.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
