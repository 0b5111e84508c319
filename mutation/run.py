"""Mutation testing of smcsq's numerical modules (``make mutation``) and its summary.

mutmut 3 copies ``src/`` into ``mutants/``, compiles every mutant of every function behind
a trampoline, records which tests reach each function, then runs, for each mutant, only
those tests (fastest first, stopping at the first failure). One mutmut run over the whole
suite would take far too long: every simulation test reaches the engine and the laws, so
a surviving mutant of ``engine.simulate`` would run most of the suite. The modules are
therefore split into *groups* (``mutation/groups.toml``), each one mutmut run with its own
focused, fast test selection, in its own folder ``mutants/<group>/`` (a ``pyproject.toml``
made from the project's, with the group's ``[tool.mutmut]``; ``src``, ``tests`` and the
data folders linked). This script runs the groups one after another (at most
``--max-children`` mutmut workers at a time) and merges their results into
``mutation/summary.md``: the score per module, every survivor with its diff, the mutants
judged equivalent (``mutation/equivalent.toml``, each with its reason and the mutated
text, so a claim that no longer matches the code is reported as stale) and every mutant
killed only by the time limit (explained in ``mutation/timeouts.toml``).

Usage::

    python mutation/run.py                     # every group afresh, then the summary
    python mutation/run.py --group engine      # one group afresh (others keep results)
    python mutation/run.py --reuse NAME...     # rerun some mutants (names or globs)
    python mutation/run.py --missing           # only groups never run or run on older code
    python mutation/run.py --summary-only      # rewrite the summary from the records
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import re
import shutil
import subprocess
import sys
import time
import tomllib
from collections import Counter
from dataclasses import dataclass, field
from fnmatch import fnmatch
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HERE = ROOT / "mutation"
SUMMARY = HERE / "summary.md"
EQUIVALENT = HERE / "equivalent.toml"
TIMEOUTS = HERE / "timeouts.toml"
GROUPS = HERE / "groups.toml"
WORK = ROOT / "mutants"
RECORDS = HERE / "results"
LINKED = ("src", "tests", "tools", "configs", "results", "docs")
KILLED = {"killed", "timeout", "caught by type check", "segfault"}


@dataclass
class Group:
    """One mutmut run: the files (and, per file, optionally only some functions) it
    mutates, the tests it runs, its time limits and its critical functions."""

    name: str
    files: list[str]
    tests: list[str]
    functions: dict[str, list[str]] = field(default_factory=dict)
    critical: list[str] = field(default_factory=list)
    timeout_multiplier: float = 3.0
    timeout_constant: float = 5.0
    note: str = ""
    widen: bool = True

    @property
    def work(self) -> Path:
        return WORK / self.name

    @property
    def record(self) -> Path:
        """The group's committed record (``mutation/results/<group>.json``): its runs,
        the status of every mutant and the diff of every mutant not plainly killed. The
        summary is made from these records, so groups run on different days (or
        machines) add up, and a lost ``mutants/`` cache loses nothing."""
        return RECORDS / f"{self.name}.json"

    def patterns(self) -> list[str]:
        """Glob patterns of the group's mutants (mutmut's mutant names)."""
        out = []
        for path in self.files:
            module = module_name(path)
            if path in self.functions:
                out += [f"{mangled(module, f)}__mutmut_*" for f in self.functions[path]]
            else:
                out.append(f"{module}.*")
        return out

    def owns(self, name: str) -> bool:
        return any(fnmatch(name, p) for p in self.patterns())

    def is_critical(self, name: str) -> bool:
        if self.critical == ["*"]:
            return True
        function = function_of(name)
        return any(function == mangled(module_name(p), f) for p in self.files
                   for f in self.critical)


def load_groups() -> list[Group]:
    data = tomllib.loads(GROUPS.read_text())
    defaults = data.get("defaults", {})
    groups = [Group(name=name, **{**defaults, **spec}) for name, spec in data["group"].items()]
    owners: dict[str, str] = {}
    for g in groups:
        for p in g.patterns():
            if p in owners:
                raise SystemExit(f"{GROUPS.name}: {p} is in groups {owners[p]} and {g.name}")
            owners[p] = g.name
    return groups


def root_config() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]


def module_name(path: str) -> str:
    return path.removeprefix("src/").removesuffix(".py").replace("/", ".")


def mangled(module: str, function: str) -> str:
    """mutmut's key of a function: ``module.x_f`` or ``module.xǁClassǁmethod``."""
    if "." in function:
        cls, meth = function.split(".", 1)
        return f"{module}.xǁ{cls}ǁ{meth}"
    return f"{module}.x_{function}"


def function_of(name: str) -> str:
    return name.rsplit("__mutmut_", 1)[0]


def module_of(name: str) -> str:
    return name.partition(".x")[0]


def toml_value(value: object) -> str:
    return json.dumps(value, ensure_ascii=False)


def group_pyproject(group: Group) -> str:
    """The project's pyproject.toml with the group's ``[tool.mutmut]`` table."""
    text = (ROOT / "pyproject.toml").read_text()
    start = text.index("[tool.mutmut]")
    nxt = re.search(r"^\[", text[start + 1:], flags=re.M)
    end = len(text) if nxt is None else start + 1 + nxt.start()
    cfg = {**root_config(), "only_mutate": group.files,
           "pytest_add_cli_args_test_selection": group.tests,
           "timeout_multiplier": group.timeout_multiplier,
           "timeout_constant": group.timeout_constant}
    table = "[tool.mutmut]\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in cfg.items())
    return text[:start] + table + "\n" + text[end:]


def prepare(group: Group, fresh: bool) -> None:
    if fresh:
        shutil.rmtree(group.work, ignore_errors=True)
    group.work.mkdir(parents=True, exist_ok=True)
    for name in LINKED:
        link = group.work / name
        if not link.exists():
            link.symlink_to(os.path.relpath(ROOT / name, group.work))
    (group.work / "pyproject.toml").write_text(group_pyproject(group))


def shared_fixture_files(group: Group) -> list[str]:
    """Test files of the group's selection with module- or session-scoped fixtures.

    mutmut maps a function to the tests during which it ran; a shared fixture runs
    during the first test that uses it only, so the other tests of its file (which may
    be the ones that check its result) would never be run against the function's
    mutants."""
    files = set()
    for arg in group.tests:
        path = ROOT / arg.split("::")[0]
        candidates = sorted(path.glob("test_*.py")) if path.is_dir() else [path]
        for f in candidates:
            if f.suffix == ".py" and f.is_file() and re.search(
                    r"scope\s*=\s*[\"'](module|session|package)", f.read_text()):
                files.add(str(f.relative_to(ROOT)))
    return sorted(files)


def widen_test_map(group: Group, files: list[str]) -> None:
    """Map every function reached by a test of ``files`` to all the tests of that file."""
    path = group.work / "mutants" / "mutmut-stats.json"
    stats = json.loads(path.read_text())
    tests = list(stats["duration_by_test"])
    by_file = {f: [t for t in tests if t.removeprefix("mutants/").split("::")[0] == f]
               for f in files}
    for function, mapped in stats["tests_by_mangled_function_name"].items():
        extra = {t for f in files if any(m.split("::")[0] == f for m in mapped)
                 for t in by_file[f]}
        stats["tests_by_mangled_function_name"][function] = sorted(set(mapped) | extra)
    path.write_text(json.dumps(stats))


def head() -> str:
    return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                          text=True).stdout.strip()


def run_group(group: Group, names: list[str], max_children: int, fresh: bool) -> int:
    commit = head() if fresh else load_record(group).get("commit", head())
    prepare(group, fresh)
    log = group.work / "mutmut.log"
    cmd = [str(Path(sys.executable).parent / "mutmut"), "run", "--max-children",
           str(max_children), *(names or group.patterns())]
    print(f"[{group.name}] mutmut run ({len(names or group.patterns())} patterns, "
          f"{len(group.tests)} test paths); progress in {log.relative_to(ROOT)}", flush=True)
    start = time.monotonic()
    shared = shared_fixture_files(group) if group.widen else []
    with log.open("w") as out:
        if shared and fresh:
            # A first run collects the stats and stops (no mutant matches the name);
            # the tests of files with shared fixtures are then all mapped to what any of
            # them reaches, and the second run tests the mutants with that map.
            subprocess.call([*cmd[:4], "no.such.mutant"], cwd=group.work, stdout=out,
                            stderr=subprocess.STDOUT)
            widen_test_map(group, shared)
        code = subprocess.call(cmd, cwd=group.work, stdout=out, stderr=subprocess.STDOUT)
    seconds = time.monotonic() - start
    previous = {} if fresh else load_record(group)
    runs = previous.get("runs", [])
    runs.append({"date": dt.datetime.now().isoformat(timespec="seconds"),
                 "seconds": round(seconds, 1), "max_children": max_children,
                 "names": names, "exit": code})
    write_record(group, runs, commit, previous)
    print(f"[{group.name}] done in {seconds / 60:.1f} min (exit {code})", flush=True)
    return code


def mutmut_results(group: Group) -> dict[str, str]:
    """Status of every mutant of the group, from mutmut's result files in mutants/."""
    from mutmut.stats import status_by_exit_code

    out: dict[str, str] = {}
    for meta in sorted((group.work / "mutants" / "src").rglob("*.py.meta")):
        codes = json.loads(meta.read_text())["exit_code_by_key"]
        for name, code in codes.items():
            if group.owns(name):
                out[name] = status_by_exit_code[code]
    return out


def mutmut_diff(group: Group, name: str) -> str:
    from mutmut.mutation.diff_apply import get_diff_for_mutant

    path = "src/" + module_of(name).replace(".", "/") + ".py"
    cwd = Path.cwd()
    os.chdir(group.work)
    try:
        return get_diff_for_mutant(name, path=path)
    finally:
        os.chdir(cwd)


def keep_earlier_kills(status: dict[str, str], previous: dict[str, str]) -> dict[str, str]:
    """``status`` with the mutants mutmut now reports "not checked" but an earlier run of
    the same code killed given their earlier status. mutmut 3.8 forgets every result when
    a group's test selection changes, and a ``--reuse`` run then tests only the mutants it
    names: the others were killed by tests that are still there (tests are added, not
    taken away, between the runs of a record), so they stay killed."""
    return {n: previous[n] if st == "not checked" and previous.get(n) in KILLED else st
            for n, st in status.items()}


def write_record(group: Group, runs: list[dict], commit: str,
                 previous: dict | None = None) -> None:
    status = mutmut_results(group)
    if previous:
        status = keep_earlier_kills(status, previous.get("status", {}))
    diffs = {n: mutmut_diff(group, n) for n, st in sorted(status.items())
             if st not in KILLED or st == "timeout"}
    import mutmut

    RECORDS.mkdir(exist_ok=True)
    group.record.write_text(json.dumps(
        {"group": group.name, "commit": commit, "runs": runs, "status": status,
         "diffs": diffs, "mutmut": mutmut.__version__}, indent=1, ensure_ascii=False,
        sort_keys=True) + "\n")


def load_record(group: Group) -> dict:
    return json.loads(group.record.read_text()) if group.record.is_file() else {}


def results(group: Group) -> dict[str, str]:
    """Status of every mutant of the group, from its record."""
    return {n: st for n, st in load_record(group).get("status", {}).items() if group.owns(n)}


def diff_of(group: Group, name: str) -> str:
    recorded = load_record(group).get("diffs", {})
    return recorded[name] if name in recorded else mutmut_diff(group, name)


def changed_lines(diff: str) -> tuple[list[str], list[str]]:
    body = diff.splitlines()[2:]
    removed = [line[1:].strip() for line in body if line.startswith("-")]
    added = [line[1:].strip() for line in body if line.startswith("+")]
    return removed, added


def group_seconds(group: Group) -> float:
    return sum(r["seconds"] for r in load_record(group).get("runs", []))


def group_last_run(group: Group) -> str:
    """When the group's last mutmut run ended (UTC), or - for a group not run."""
    runs = load_record(group).get("runs", [])
    return runs[-1]["date"].replace("T", " ")[:16] if runs else "-"


def stale_files(group: Group) -> list[str]:
    """The group's mutated files that differ between the commit its last fresh run
    mutated (recorded) and HEAD: its results are on older code."""
    record = load_record(group)
    if not any(not r["names"] for r in record.get("runs", [])):
        return []
    return [path for path in group.files
            if subprocess.run(["git", "diff", "--quiet", record.get("commit", "HEAD"), "HEAD",
                               "--", path], cwd=ROOT).returncode != 0]


def claims(path: Path) -> dict[str, dict]:
    return tomllib.loads(path.read_text()) if path.is_file() else {}


def summarise(groups: list[Group]) -> str:
    status: dict[str, str] = {}
    owner: dict[str, Group] = {}
    for g in groups:
        for name, st in results(g).items():
            status[name] = st
            owner[name] = g
    eq_claims, to_claims = claims(EQUIVALENT), claims(TIMEOUTS)
    survivors = sorted(n for n, s in status.items() if s not in KILLED and s != "not checked")
    timeouts = sorted(n for n, s in status.items() if s == "timeout")
    diffs = {n: diff_of(owner[n], n) for n in survivors + timeouts}

    def matches(claim: dict | None, name: str) -> bool:
        """A claim names the mutated line (``mutated``), or for a mutant that only
        deletes lines the deleted one (``deleted``)."""
        if claim is None:
            return False
        removed, added = changed_lines(diffs[name])
        if "mutated" in claim:
            return claim["mutated"].strip() in added
        return not added and claim.get("deleted", "").strip() in removed

    equivalent = {n: eq_claims[n]["reason"] for n in survivors if matches(eq_claims.get(n), n)}
    real = [n for n in survivors if n not in equivalent]
    stale = [n for n in survivors if n in eq_claims and n not in equivalent]
    stale += [n for n in timeouts if n in to_claims and not matches(to_claims[n], n)]
    ran = {g.name for g in groups if g.record.is_file()}

    def checked(name: str) -> bool:
        """A claim can be judged only when its group ran and its mutant was tested (a
        claim on a mutant that no longer exists in a group that ran is judged too)."""
        if status.get(name) == "not checked":
            return False
        return name in status or any(g.owns(name) for g in groups if g.name in ran)

    unused = sorted(n for n in (set(eq_claims) - set(survivors)) | (set(to_claims) - set(timeouts))
                    if checked(n))
    unchecked = sum(not checked(n) for n in set(eq_claims) | set(to_claims))
    unexplained = [n for n in timeouts if not matches(to_claims.get(n), n)]

    modules = sorted({module_of(n) for n in status})
    rows, total = [], Counter()
    for module in modules:
        mine = [n for n in status if module_of(n) == module]
        ran = [n for n in mine if status[n] != "not checked"]
        unrun = len(mine) - len(ran)
        killed = sum(status[n] in KILLED for n in ran)
        timed = sum(status[n] == "timeout" for n in ran)
        eq = sum(n in equivalent for n in ran)
        survived = sum(n in real for n in ran)
        score = f"{100 * killed / (len(ran) - eq):.1f} %" if len(ran) > eq else "-"
        rows.append(f"| `{module}` | {len(ran)} | {killed} | {timed} | {eq} | {survived} | "
                    f"{score} | {unrun} |")
        total.update(mutants=len(ran), killed=killed, timeout=timed, eq=eq,
                     survived=survived, unrun=unrun)
    score = total["killed"] / max(1, total["mutants"] - total["eq"])
    critical = [n for n in real if owner[n].is_critical(n)]
    not_run = [g.name for g in groups if not g.record.is_file()]
    stale_groups = [g.name for g in groups if stale_files(g)]
    # the summary is made from the records alone (mutmut need not be installed)
    versions = sorted({load_record(g).get("mutmut", "3.8.1") for g in groups
                       if g.record.is_file()}) or ["(none run)"]

    cfg = root_config()
    seconds = sum(group_seconds(g) for g in groups)
    lines = [
        "# Mutation testing: summary",
        "",
        f"Written by `make mutation` (`mutation/run.py`, mutmut {', '.join(versions)}) on "
        f"{dt.date.today().isoformat()}. Do not edit by hand; equivalent mutants are "
        "declared in `mutation/equivalent.toml`, the reasons for timeouts in "
        "`mutation/timeouts.toml`, the groups and their tests in `mutation/groups.toml`.",
        "",
        "Score = killed / (mutants - equivalent); a mutant is killed when one of the tests "
        "that reach its function fails (or, counted separately below, runs out of time). "
        "Not mutated: " + ", ".join(f"lines matching `{p}`"
                                    for p in cfg.get("do_not_mutate_patterns", [])) + ".",
        "",
        *([f"**Incomplete run: {total['unrun']} of {total['unrun'] + total['mutants']} "
           "mutants were not run; the scores cover only the mutants that were.**", ""]
          if total["unrun"] else []),
        *([f"**Groups not run: {', '.join(not_run)}.**", ""] if not_run else []),
        *([f"**Groups whose files changed after their last run (their results are on older "
           f"code): {', '.join(stale_groups)}.**", ""] if stale_groups else []),
        "| module | mutants | killed | of them timeouts | equivalent | survived | score "
        "| not run |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        *rows,
        f"| **all** | {total['mutants']} | {total['killed']} | {total['timeout']} | "
        f"{total['eq']} | {total['survived']} | **{100 * score:.1f} %** | {total['unrun']} |",
        "",
        f"Survivors in the law, T, feed-forward, seed and point-ID code: **{len(critical)}**"
        + (": " + ", ".join(f"`{n}`" for n in critical) if critical else "") + ".",
        "",
        f"Mutation run time (wall, all groups, {len(groups) - len(not_run)} of "
        f"{len(groups)} run): **{seconds / 60:.0f} min**.",
        "",
        "## Groups",
        "",
        "| group | mutated | tests | time limit | wall time | last run ended |",
        "| --- | --- | --- | --- | ---: | --- |",
    ]
    for g in groups:
        mutated = ", ".join(
            f"`{p.removeprefix('src/smcsq/')}`"
            + (f" ({', '.join(g.functions[p])})" if p in g.functions else "")
            for p in g.files)
        tests = "<br>".join(f"`{t}`" for t in g.tests)
        lines.append(f"| {g.name} | {mutated} | {tests} | {g.timeout_multiplier:g} x "
                     f"(tests + {g.timeout_constant:g} s) | {group_seconds(g) / 60:.1f} min | "
                     f"{group_last_run(g)} |")
    lines.append("")
    if stale or unused or unexplained:
        lines += ["## Claims to re-examine", ""]
        lines += [f"* `{n}`: the mutated text no longer matches its claim" for n in stale]
        lines += [f"* `{n}`: no longer a survivor or timeout; remove the claim"
                  for n in unused]
        lines += [f"* `{n}`: a timeout without an explanation in `mutation/timeouts.toml`"
                  for n in unexplained]
        lines.append("")
    if unchecked:
        lines += [f"{unchecked} claims (equivalent or timeout) are on mutants of groups, or parts "
                  "of groups, not run here; they were not checked.", ""]
    lines += ["## Survivors", ""]
    if not real:
        lines += ["None.", ""]
    for name in real:
        lines += [f"### `{name}`", "", "```diff", *diffs[name].splitlines()[2:], "```", ""]
    lines += ["## Killed by the time limit", ""]
    if not timeouts:
        lines += ["None.", ""]
    for name in timeouts:
        removed, added = changed_lines(diffs[name])
        change = "; ".join(f"`{a}` -> `{b}`" for a, b in zip(removed, added, strict=False))
        reason = to_claims[name]["reason"].strip() if name in to_claims else "(unexplained)"
        lines.append(f"* `{name}`: {change}. {reason}")
    lines += ["", "## Equivalent mutants", ""]
    if not equivalent:
        lines += ["None.", ""]
    for name, reason in equivalent.items():
        removed, added = changed_lines(diffs[name])
        change = "; ".join(f"`{a}` -> `{b}`" for a, b in zip(removed, added, strict=False)) or (
            "; ".join(f"`{a}` deleted" for a in removed))
        lines.append(f"* `{name}`: {change}. {' '.join(reason.split())}")
    lines.append("")
    return "\n".join(lines)


def declare(groups: list[Group], names: list[str], reason: str) -> int:
    """Append equivalence claims for ``names`` (survivors of a run) to equivalent.toml."""
    known = claims(EQUIVALENT)
    entries = []
    for name in names:
        group = next((g for g in groups if g.owns(name)), None)
        if group is None:
            print(f"{name}: in no group", file=sys.stderr)
            return 2
        removed, added = changed_lines(diff_of(group, name))
        if name in known or not (added or removed):
            print(f"{name}: already claimed or no changed line; skipped", file=sys.stderr)
            continue
        key, line = ("mutated", added[0]) if added else ("deleted", removed[0])
        entries.append(f"\n[{toml_value(name)}]\n{key} = {toml_value(line.strip())}\n"
                       f"reason = {toml_value(' '.join(reason.split()))}\n")
    with EQUIVALENT.open("a") as out:
        out.writelines(entries)
    print(f"declared {len(entries)} equivalent mutant(s)")
    return 0


def rekey(groups: list[Group]) -> int:
    """Follow the claims of ``groups`` to their mutants' new numbers after a source
    change renumbered them: a claim whose mutant is no longer an unkilled one with its
    mutated text moves to the one unkilled mutant of the same function with that text;
    with none, it is dropped (the mutant is killed or gone); with several, kept and
    named."""
    text = EQUIVALENT.read_text()
    known = claims(EQUIVALENT)
    header = re.compile(r'^\["(smcsq\.[^"]+)"\]$', re.M)
    blocks = {m.group(1): m for m in header.finditer(text)}
    moves: dict[str, str | None] = {}
    for g in groups:
        status = results(g)

        def line_of(name: str, g: Group = g) -> tuple[str, str] | None:
            removed, added = changed_lines(diff_of(g, name))
            if added:
                return "mutated", added[0].strip()
            return ("deleted", removed[0].strip()) if removed else None

        for name, claim in known.items():
            if not g.owns(name):
                continue
            want = ("mutated", claim["mutated"]) if "mutated" in claim else (
                "deleted", claim.get("deleted", ""))
            if name in status and status[name] not in KILLED and line_of(name) == want:
                continue
            prefix = name.rsplit("__mutmut_", 1)[0] + "__mutmut_"
            found = [m for m, st in status.items() if m.startswith(prefix)
                     and st not in KILLED and m not in known and line_of(m) == want]
            if len(found) > 1:
                print(f"{name}: {len(found)} mutants match its text; kept", file=sys.stderr)
                continue
            moves[name] = found[0] if found else None
    out, last = [], 0
    ordered = sorted(blocks.values(), key=lambda m: m.start())
    for i, m in enumerate(ordered):
        name = m.group(1)
        if name not in moves:
            continue
        end = ordered[i + 1].start() if i + 1 < len(ordered) else len(text)
        out.append(text[last:m.start()])
        if moves[name] is not None:
            out.append(f"[{toml_value(moves[name])}]" + text[m.end():end])
            print(f"{name} -> {moves[name]}")
        else:
            print(f"{name}: killed or gone; claim dropped")
        last = end
    out.append(text[last:])
    EQUIVALENT.write_text("".join(out).replace("\n\n\n\n", "\n\n"))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="with --reuse: mutant names or globs")
    parser.add_argument("--group", action="append", default=[],
                        help="run only this group (repeatable); the others keep results")
    parser.add_argument("--max-children", type=int, default=2)
    parser.add_argument("--reuse", action="store_true",
                        help="rerun the named mutants in their groups' existing folders")
    parser.add_argument("--unsettled", action="store_true",
                        help="with --reuse: rerun the group's mutants not yet killed "
                             "(survivors, not run, no tests) after tests were added")
    parser.add_argument("--missing", action="store_true",
                        help="run only the groups without a record, or whose files changed "
                             "since their record")
    parser.add_argument("--summary-only", action="store_true")
    parser.add_argument("--rekey", action="store_true",
                        help="follow the claims of the groups (--group) to their mutants' "
                             "new numbers after a source change (see rekey)")
    parser.add_argument("--declare-equivalent", metavar="REASON",
                        help="append the named survivors to equivalent.toml with REASON "
                             "(their mutated lines are filled in from the diffs)")
    args = parser.parse_args(argv)
    groups = load_groups()
    if args.declare_equivalent:
        return declare(groups, args.names, args.declare_equivalent)
    if args.rekey:
        return rekey([g for g in groups if not args.group or g.name in args.group])
    unknown = set(args.group) - {g.name for g in groups}
    if unknown:
        parser.error(f"unknown group(s) {sorted(unknown)}; groups: {[g.name for g in groups]}")
    if args.names and not args.reuse:
        parser.error("mutant names need --reuse")
    code = 0
    if not args.summary_only:
        for g in groups:
            if args.group and g.name not in args.group:
                continue
            if args.missing and g.record.is_file() and not stale_files(g):
                continue
            if args.reuse and args.unsettled:
                names = sorted(n for n, st in results(g).items() if st not in KILLED)
                if not names:
                    continue
                code = run_group(g, names, args.max_children, fresh=False) or code
            elif args.reuse:
                names = [n for n in args.names
                         if any(fnmatch(n, p) or fnmatch(p, n) or n.startswith(p[:-1])
                                for p in g.patterns())] if args.names else []
                if args.names and not names:
                    continue
                code = run_group(g, names, args.max_children, fresh=False) or code
            else:
                code = run_group(g, [], args.max_children, fresh=True) or code
    SUMMARY.write_text(summarise(groups))
    counts = Counter(s for g in groups for s in results(g).values())
    print(f"{sum(counts.values())} mutants: " + ", ".join(f"{v} {k}" for k, v in counts.items()))
    print(f"wrote {SUMMARY.relative_to(ROOT)}")
    if code:
        print(f"a mutmut run exited with {code}; see mutants/<group>/mutmut.log",
              file=sys.stderr)
    return code


if __name__ == "__main__":
    raise SystemExit(main())
