"""The documentation: README.md and the site under docs/ (mkdocs.yml).

* The site builds with ``mkdocs build --strict`` (a broken page, link, anchor, API
  reference or generator fails), and its generated references cover every command and
  every file-format field.
* Every fenced code block of README.md and docs/**/*.md carries a mark on the line
  before it (docs/development.md, "Code blocks in the docs"): ``<!-- run -->`` blocks
  are run here (``smcsq`` shell lines through the CLI, Python through the interpreter,
  YAML through ``smcsq validate``), each in a scratch folder holding copies of
  ``configs/`` and ``results/``; ``<!-- excerpt: why -->`` blocks are not.
* The numbers and lists the pages state that could go stale silently are checked
  against the code (constants, the typer app, the test markers) and the committed
  results: each claim below is a phrase that must appear in its page and a value it
  must agree with.
"""

from __future__ import annotations

import ast
import contextlib
import csv
import glob
import html
import importlib.util
import json
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = sorted([ROOT / "README.md", *DOCS.rglob("*.md")])
SRC = ROOT / "src" / "smcsq"


def _hooks():
    spec = importlib.util.spec_from_file_location("smcsq_docs_hooks", DOCS / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


hooks = _hooks()


def rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


def text(name: str) -> str:
    return (ROOT / name).read_text(encoding="utf-8")


def flat(name: str) -> str:
    """A page's text with its line breaks as spaces (phrases may wrap)."""
    return " ".join(text(name).split())


# --- the site --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict",
                           "--site-dir", str(out)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log
    assert "WARNING" not in log, log
    return out


def html_text(site: Path, page: str) -> str:
    raw = (site / page / "index.html").read_text(encoding="utf-8")
    return re.sub(r"\s+", " ", html.unescape(re.sub(r"<[^>]+>", "", raw)))


def test_the_site_builds_strictly_and_offline(site):
    index = (site / "index.html").read_text(encoding="utf-8")
    # No web fonts or CDN assets: every stylesheet and script is the site's own.
    assert "fonts.googleapis" not in index and "fonts.gstatic" not in index
    for ref in re.findall(r'<(?:link|script)[^>]+(?:href|src)="([^"]+)"', index):
        assert not ref.startswith(("http:", "https:", "//")), ref


def test_the_command_reference_is_the_typer_app(site):
    page = html_text(site, "reference/commands")
    for record in hooks.command_records():
        command = record["command"]
        if record["name"]:
            assert f"smcsq {record['name']}" in page
        for param in command.params:
            for opt in getattr(param, "opts", []):
                if opt.startswith("-"):
                    assert opt in page, (record["name"], opt)


@pytest.mark.parametrize("kind, page", [("scenario", "reference/scenario"),
                                        ("sweep", "reference/sweep"),
                                        ("tune", "reference/tune")])
def test_the_file_references_are_the_schemas(site, kind, page):
    schema = hooks.schema(kind)
    shown = html_text(site, page)
    for model in [schema, *schema.get("$defs", {}).values()]:
        for field, node in model.get("properties", {}).items():
            assert field in shown, (kind, field)
            description = " ".join(node.get("description", "").split())
            assert description.replace("``", "`").replace("`", "")[:40] in shown, (
                kind, field, description)


def test_the_thesis_tables_are_the_committed_results(site):
    page = html_text(site, "thesis")
    for name in ("msd_tracked_state", "aircraft_tracked_state"):
        for table in ("control_effort", "tracking_accuracy", "rms_error"):
            path = ROOT / "results" / "sweeps" / name / "tables" / f"{table}.csv"
            assert f"results/sweeps/{name}/tables/{table}.csv" in page
            for row in list(csv.reader(path.open()))[1:]:
                for cell in row[1:]:
                    value = float(cell)
                    if math.isfinite(value):
                        assert f"{value:.4g}" in page, (name, table, row[0], cell)


def test_the_python_reference_documents_the_api(site):
    page = html_text(site, "reference/python")
    for name in ("load", "simulate", "sweep", "monte_carlo", "Scenario", "Result",
                 "DesignFacts", "Plant", "InputError", "trim_linear_plant"):
        assert name in page
    assert "Read, validate and design a scenario" in page  # a docstring, rendered


# --- code blocks -----------------------------------------------------------------------

MARK = re.compile(r"^\s*<!-- (run|excerpt)(?::\s*(.*?))?\s*-->\s*$")
FENCE = re.compile(r"^(\s*)(`{3,}|~{3,})\s*([\w+-]*)")


@dataclass
class Block:
    page: Path
    line: int  # 1-based line of the opening fence
    lang: str
    mark: str | None  # "run", "excerpt" or None
    arg: str
    code: str

    @property
    def where(self) -> str:
        return f"{rel(self.page)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    lines = page.read_text(encoding="utf-8").splitlines()
    out, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, fence, lang = m.groups()
        j = i + 1
        while j < len(lines) and not lines[j].strip().startswith(fence):
            j += 1
        body = [line[len(indent):] if line.startswith(indent) else line.lstrip()
                for line in lines[i + 1:j]]
        mark = MARK.match(lines[i - 1]) if i > 0 else None
        out.append(Block(page, i + 1, lang, mark.group(1) if mark else None,
                         (mark.group(2) or "") if mark else "", "\n".join(body) + "\n"))
        i = j + 1
    return out


ALL_BLOCKS = [b for page in PAGES for b in blocks(page)]
RUNNABLE = {"sh", "python", "yaml"}


def test_the_pages_have_code_blocks():
    assert len(ALL_BLOCKS) > 40
    assert sum(b.mark == "run" for b in ALL_BLOCKS) > 20


def test_every_code_block_is_run_or_marked_as_an_excerpt():
    bad = [f"{b.where}: no <!-- run --> or <!-- excerpt: why --> on the line before"
           for b in ALL_BLOCKS if b.mark is None]
    bad += [f"{b.where}: an excerpt says why it is one" for b in ALL_BLOCKS
            if b.mark == "excerpt" and not b.arg]
    bad += [f"{b.where}: only sh, python and yaml blocks can run (this is {b.lang!r})"
            for b in ALL_BLOCKS if b.mark == "run" and b.lang not in RUNNABLE]
    bad += [f"{b.where}: a path for a {b.lang} block" for b in ALL_BLOCKS
            if b.mark == "run" and b.arg and b.lang != "yaml"]
    assert not bad, "\n".join(bad)


def test_the_block_parser_sees_marks_and_fences(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("<!-- run -->\n```sh\nsmcsq list\n```\n\n```python\nx = 1\n```\n"
                    "<!-- excerpt: output -->\n  ```text\n  a\n  ```\n"
                    "<!-- run: configs/x.yaml -->\n```yaml\na: 1\n```\n")
    found = blocks(page)
    assert [(b.mark, b.lang, b.arg, b.code) for b in found] == [
        ("run", "sh", "", "smcsq list\n"), (None, "python", "", "x = 1\n"),
        ("excerpt", "text", "output", "a\n"), ("run", "yaml", "configs/x.yaml", "a: 1\n")]


def commands(block: Block) -> list[list[str]]:
    """The ``smcsq`` command lines of a shell block (``\\`` continuations joined,
    comments dropped)."""
    joined = block.code.replace("\\\n", " ")
    out = []
    for line in joined.splitlines():
        words = shlex.split(line, comments=True)
        if words:
            out.append(words)
    return out


def scratch(tmp_path: Path) -> Path:
    folder = tmp_path / "scratch"
    folder.mkdir(parents=True)
    shutil.copytree(ROOT / "configs", folder / "configs")
    shutil.copytree(ROOT / "results", folder / "results")
    return folder


def _env() -> dict[str, str]:
    return {**os.environ, "NO_COLOR": "1", "PYTHONPATH": str(ROOT / "src")}


def run_smcsq(words: list[str], cwd: Path, where: str) -> None:
    assert words[0] == "smcsq", f"{where}: a run block holds only smcsq commands: {words}"
    args = []
    for word in words[1:]:
        matches = sorted(glob.glob(word, root_dir=cwd)) if any(c in word for c in "*?[") \
            and not word.startswith(("-", "'")) and "=" not in word else []
        args += matches or [word]
    proc = subprocess.run([sys.executable, "-m", "smcsq", *args], cwd=cwd, env=_env(),
                          capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, (f"{where}: `{shlex.join(words)}` exited "
                                  f"{proc.returncode}\n{proc.stdout}\n{proc.stderr}")


PYTHON_RUNNER = """
import json, sys
blocks = json.load(open(sys.argv[1]))
namespace = {"__name__": "__main__"}
for where, code in blocks:
    exec(compile(code, where, "exec"), namespace)
"""


def run_python(chunks: list[Block], cwd: Path) -> None:
    listing = cwd / ".doc_blocks.json"
    listing.write_text(json.dumps([(b.where, b.code) for b in chunks]))
    proc = subprocess.run([sys.executable, "-c", PYTHON_RUNNER, str(listing)], cwd=cwd,
                          env={**_env(), "MPLBACKEND": "Agg"}, capture_output=True,
                          text=True, timeout=600, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, f"{chunks[0].where}..:\n{proc.stdout}\n{proc.stderr}"


RUN_PAGES = sorted({b.page for b in ALL_BLOCKS if b.mark == "run"})


@pytest.mark.parametrize("page", RUN_PAGES, ids=[rel(p) for p in RUN_PAGES])
def test_run_blocks(page, tmp_path):
    """The page's shell and YAML blocks in order in one scratch folder, then its Python
    blocks in order in one interpreter, in a fresh one."""
    mine = [b for b in blocks(page) if b.mark == "run"]
    folder = scratch(tmp_path)
    for block in mine:
        if block.lang == "sh":
            lines = commands(block)
            assert lines, f"{block.where}: an empty run block"
            for words in lines:
                run_smcsq(words, folder, block.where)
        elif block.lang == "yaml":
            target = folder / (block.arg or f"doc_block_{block.line}.yaml")
            assert not target.exists(), f"{block.where}: {block.arg} would replace a file"
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(block.code, encoding="utf-8")
            run_smcsq(["smcsq", "validate", str(target.relative_to(folder))], folder,
                      block.where)
    python = [b for b in mine if b.lang == "python"]
    if python:
        run_python(python, scratch(tmp_path / "py"))


# --- claims ----------------------------------------------------------------------------

def _value(node: ast.AST) -> object:
    """A module-level constant's value: numbers and arithmetic on them only."""
    if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        return -_value(node.operand)  # type: ignore[operator]
    if isinstance(node, ast.BinOp):
        a, b = _value(node.left), _value(node.right)
        ops = {ast.Add: lambda: a + b, ast.Sub: lambda: a - b, ast.Mult: lambda: a * b,
               ast.Div: lambda: a / b, ast.Pow: lambda: a ** b, ast.LShift: lambda: a << b}
        return ops[type(node.op)]()  # type: ignore[operator]
    raise ValueError("not a number")


def constants() -> dict[str, set]:
    """Every module-level ``NAME = number`` of the package, wherever it is defined."""
    found: dict[str, set] = {}
    for path in SRC.rglob("*.py"):
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            target = (node.targets[0] if isinstance(node, ast.Assign) and len(node.targets) == 1
                      else node.target if isinstance(node, ast.AnnAssign) else None)
            if isinstance(target, ast.Name) and node.value is not None:
                with contextlib.suppress(ValueError, KeyError, TypeError):
                    found.setdefault(target.id, set()).add(_value(node.value))
    return found


CONSTANTS = constants()


def constant(name: str) -> float:
    values = CONSTANTS.get(name, set())
    assert len(values) == 1, f"constant {name}: {values or 'not found'} in {SRC}"
    return next(iter(values))


def limits_row(what: str) -> str:
    for line in text("docs/outputs.md").splitlines():
        if line.startswith(f"| {what} |"):
            return line
    raise AssertionError(f"docs/outputs.md: no limits row {what!r}")


LIMITS = [
    # (row, phrase in it, constant, value the phrase states)
    ("a YAML document", "at most 1,000,000 values", "MAX_VALUES", 1_000_000),
    ("a YAML document", "64 levels of nesting", "MAX_DEPTH", 64),
    ("a run", "at most 1 GiB per controller", "MAX_RUN_BYTES", 2 ** 30),
    ("a run", "at most 5e7 step equivalents", "MAX_WORK", 5e7),
    ("a run", "× 2.5 on the nonlinear F-16", "WORK_NONLINEAR", 2.5),
    ("a run", "at most 100 controllers", "MAX_CONTROLLERS", 100),
    ("a run", "100 metric windows", "MAX_WINDOWS", 100),
    ("a plant", "at most 400 states", "MAX_STATES", 400),
    ("a plant", "at most 1e12 in magnitude", "MAX_ENTRY", 1e12),
    ("a sweep", "at most 100,000 points", "MAX_POINTS", 100_000),
    ("a Monte Carlo", "at most 1 GiB", "MAX_MC_BYTES", 2 ** 30),
    ("a Monte Carlo", "400 bytes a row", "MC_BYTES_PER_ROW", 400),
    ("tune files", "at most 100 dimensions", "MAX_DIMENSIONS", 100),
    ("tune files", "1000 values per `choice`", "MAX_CHOICES", 1000),
    ("tune files", "1200 values to validate in all", "MAX_PROBES", 1200),
    ("result files", "above 256 MiB", "MAX_RESULT_BYTES", 256 * 2 ** 20),
    ("numerics", "`gamma` ≤ 1e9", "MAX_GAMMA", 1e9),
    ("numerics", "≥ 1e-6 internal steps", "MIN_LAG_STEPS", 1e-6),
    ("numerics", "at most 1e3 per internal step", "MAX_RATE_PER_STEP", 1e3),
    ("numerics", "k ≤ 1000", "MAX_STEP_DIVISOR", 1000),
]


@pytest.mark.parametrize("row, phrase, name, value", LIMITS,
                         ids=[f"{n}" for _, _, n, _ in LIMITS])
def test_the_limits_table_states_the_constants(row, phrase, name, value):
    assert phrase in limits_row(row)
    assert constant(name) == value


def test_the_limits_table_states_the_schema_bounds():
    scenario = hooks.schema("scenario")
    carts = scenario["$defs"]["MassSpringDamper"]["properties"]["carts"]
    assert "(200 carts)" in limits_row("a plant") and carts["maximum"] == 200
    names = limits_row("names")
    assert "at most 120 characters" in names
    assert scenario["properties"]["name"]["anyOf"][0]["pattern"].endswith("{0,119}$")
    controller_name = scenario["$defs"]["ControllerModel"]["properties"]["name"]["anyOf"][0]
    assert controller_name["maxLength"] == 120 and "+" in controller_name["pattern"]
    assert "131,072 characters" in limits_row("result files")
    assert csv.field_size_limit() == 131_072


@pytest.mark.parametrize("field, value, cap", [("dt", 1e-6, "max 5e6"),
                                               ("max_step", 1e-7, "max 2e7")])
def test_the_sample_caps_are_the_ones_stated(field, value, cap):
    import smcsq

    assert cap.replace("max ", "") in limits_row("a run")
    simulation = {"t_final": 10.0, "dt": 1e-3, field: value}
    with pytest.raises(smcsq.InputError, match=cap):
        smcsq.load({"plant": {"model": "mass_spring_damper"}, "controllers": ["squaring"],
                    "design": {"Q": {"track": "cart3_pos", "weight": 1e9}, "R": 10.0,
                               "gamma": 20.0}, "simulation": simulation})


def test_the_warning_and_engine_thresholds_are_the_ones_stated():
    outputs = flat("docs/outputs.md")
    assert "a closed-loop pole faster than 1000 rad/s" in outputs
    assert constant("BANDWIDTH_LIMIT") == 1e3
    assert "more than 10 times its actuator's position limit" in outputs
    assert constant("PEAK_FACTOR") == 10.0
    assert "above 400 such states it is stepped" in flat("docs/delays.md")
    assert constant("_MAX_AUGMENTED") == 400
    assert "at most three lines a panel" in outputs and constant("_MAX_NOTES") == 3


def test_the_monte_carlo_progress_is_described_as_it_is():
    page = flat("docs/uncertainty.md")
    assert ("a plain line for each batch of 16 realisations (for 200 realisations, one "
            "every 8 %)") in page
    assert constant("BATCH") == 16 and 100 * 16 / 200 == 8


def slow_tests() -> list[str]:
    """Tests carrying the ``slow`` marker (decorated functions; a module marker counts
    every test of its module)."""
    found = []
    for path in sorted((ROOT / "tests").glob("test_*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        module_marked = any(isinstance(n, ast.Assign) and "pytest.mark.slow" in ast.unparse(n)
                            and any(getattr(t, "id", "") == "pytestmark" for t in n.targets)
                            for n in tree.body)
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and node.name.startswith("test"):
                marks = [ast.unparse(d) for d in node.decorator_list]
                if module_marked or any(m.startswith("pytest.mark.slow") for m in marks):
                    found.append(f"{path.name}::{node.name}")
    return found


NUMBER_WORDS = {3: "Three", 4: "Four", 5: "Five", 6: "Six", 7: "Seven", 8: "Eight", 9: "Nine",
                10: "Ten", 11: "Eleven", 12: "Twelve"}


def test_the_number_of_slow_tests_is_the_one_stated():
    count = len(slow_tests())
    assert count >= 1
    assert f"the {count} tests marked `slow`" in text("README.md")
    assert f"{NUMBER_WORDS.get(count, count)} tests carry the `slow` marker" in \
        flat("docs/development.md")
    pyproject = text("pyproject.toml")
    assert "-m 'not slow and not cluster'" in pyproject and "test-slow:" in text("Makefile")


def test_the_commands_named_are_the_commands_that_exist():
    names = {r["name"] for r in hooks.command_records() if r["name"]}
    assert len(names) >= 11
    readme = text("README.md")
    for name in names:  # the README names every command
        assert f"smcsq {name}" in readme, name
    used = set()
    for page in PAGES:
        code = [b.code for b in blocks(page)] + re.findall(r"`([^`\n]+)`",
                                                         page.read_text(encoding="utf-8"))
        for chunk in code:
            used |= set(re.findall(r"(?:^|[\s;(])smcsq ([a-z][a-z-]*)", chunk))
    assert used - names == set(), used - names


def test_the_exit_statuses_are_the_ones_stated():
    app = hooks.cli_app()
    cli = next(m for m in list(sys.modules.values()) if getattr(m, "app", None) is app)
    table = [line for line in text("docs/outputs.md").split("## Exit statuses")[1]
             .split("##")[0].splitlines() if re.match(r"\| \d+ \|", line)]
    statuses = [int(line.split("|")[1]) for line in table]
    assert statuses == [0, cli.EXIT_DIVERGED, cli.EXIT_INPUT, cli.EXIT_INTERRUPTED]
    assert statuses == [0, 1, 2, 130]
    assert "`run --strict`" in table[1] and "bad input" in table[2] and "Ctrl-C" in table[3]


def test_the_readme_is_short_and_names_the_two_commands():
    readme = text("README.md")
    assert len(readme.splitlines()) <= 200
    assert "make run" in readme and "make test" in readme and "CI runs `.ci/run`" in readme
    assert "make test" in text(".ci/run")
    assert (ROOT / "docs" / "figures" / "msd_track_cart3_tracking_error.png").is_file()


def test_the_performance_table_is_its_own_file():
    assert "<!-- include: performance_table.md -->" in text("docs/performance.md")
    table = text("docs/performance_table.md")
    assert "make bench" in table and re.search(r"\d{4}-\d\d-\d\d", table)


# --- numbers against the committed results --------------------------------------------

def golden(name: str) -> dict[tuple[str, str, str], float]:
    path = ROOT / "results" / name / "metrics.csv"
    rows = list(csv.DictReader(path.open(encoding="utf-8")))
    return {(r["controller"], r["variable"], r["metric"]): float(r["value"]) for r in rows}


def printed(value: float, shown: str) -> bool:
    """``value`` rounds to ``shown`` at the digits printed ("0.0169", "4.618e-4")."""
    mantissa, _, exponent = shown.partition("e")
    decimals = len(mantissa.partition(".")[2])
    scale = 10.0 ** int(exponent or 0)
    return abs(value - float(shown)) <= 0.5 * 10.0 ** -decimals * scale * (1 + 1e-9)


def test_the_thesis_observations_are_the_committed_results():
    page = flat("docs/thesis.md")
    ratios = {}
    for k in (1, 2, 3, 4):
        g = golden(f"msd_track_cart{k}")
        var = f"cart{k}_pos"
        ratios[k] = g[("pseudo_inverse", var, "rms_error")] / g[("squaring", var, "rms_error")]
        assert printed(g[("pseudo_inverse", "total", "control_effort")], "2.985")
    assert "22–37× smaller" in page and "(22× for carts 2 and 3, 37× for carts 1 and 4)" in page
    assert [round(ratios[k]) for k in (1, 2, 3, 4)] == [37, 22, 22, 37]
    assert "22–37× smaller" in flat("README.md")

    fp = golden("aircraft_flight_path")
    pinv = fp[("pseudo_inverse", "gamma_fp", "rms_error")]
    sq = fp[("squaring", "gamma_fp", "rms_error")]
    assert "246× smaller" in page and "(0.048 rad against 11.8 rad)" in page
    assert round(pinv / sq) == 246 and printed(sq, "0.048") and printed(pinv, "11.8")
    assert "246× smaller" in flat("README.md")
    assert "(742 against 51)" in page
    assert round(fp[("pseudo_inverse", "throttle", "control_effort")]) == 742
    assert round(fp[("squaring", "throttle", "control_effort")]) == 51

    to = golden("aircraft_throttle_only")
    assert "(0.034 rad RMS)" in page and printed(to[("squaring", "gamma_fp", "rms_error")], "0.034")
    assert "diverges at t ≈ 8.5 s" in page
    assert printed(to[("pseudo_inverse", "total", "divergence_time")], "8.5")

    no = golden("msd_nonoptimal_input")
    sq_no = no[("squaring", "cart3_pos", "rms_error")]
    assert "about 0.10 m" in page and printed(sq_no, "0.10")
    assert "That is 7× better" in page
    assert round(no[("pseudo_inverse", "cart3_pos", "rms_error")] / sq_no) == 7
    assert "0.0027 m of the consistent case" in page
    assert printed(golden("msd_track_cart3")[("squaring", "cart3_pos", "rms_error")], "0.0027")

    gr = golden("aircraft_gust_reaching")
    assert "(0.048 to 0.055 rad)" in page
    assert printed(gr[("squaring", "gamma_fp", "rms_error")], "0.048")
    assert printed(gr[("squaring_sat", "gamma_fp", "rms_error")], "0.055")
    half = gr[("pseudo_inverse_sat", "gamma_fp", "rms_error")] / gr[
        ("pseudo_inverse", "gamma_fp", "rms_error")]
    assert "It halves the pseudo-inverse law's error, but from 11.8 rad" in page
    assert 0.4 < half < 0.6 and printed(gr[("pseudo_inverse", "gamma_fp", "rms_error")], "11.8")


def test_the_delay_and_failure_numbers_are_the_committed_results():
    page = flat("docs/delays.md")
    ad = golden("aircraft_actuator_delay")
    assert "(diverged at t = 0.023 s)" in page
    assert printed(ad[("squaring", "total", "divergence_time")], "0.023")
    assert "at 0.47 rad RMS flight-path error instead of 0.048 rad without delay" in page
    assert printed(ad[("squaring_q1e3", "gamma_fp", "rms_error")], "0.47")
    assert printed(golden("aircraft_flight_path")[("squaring", "gamma_fp", "rms_error")], "0.048")
    ef = golden("aircraft_elevator_failure")
    for controller, shown in (("nominal", "0.026"), ("reconfigured", "0.028"),
                              ("throttle_only", "0.034")):
        assert f"| `{controller}`" in page and f"| {shown} rad |" in page
        assert printed(ef[(controller, "gamma_fp", "rms_error@after_failure")], shown)
    assert "| `pseudo_inverse` | diverged at t = 15.9 s |" in page
    assert printed(ef[("pseudo_inverse", "total", "divergence_time")], "15.9")
    assert "already drifting before the failure (4.9 rad RMS)" in page
    assert printed(ef[("pseudo_inverse", "gamma_fp", "rms_error@before_failure")], "4.9")


def test_the_delay_margins_stated_are_the_designs():
    import smcsq

    readme = flat("README.md")
    assert "17.63 ms for the chain's cart-3 design, 0.0382 ms for the aircraft's" in readme
    cart3 = smcsq.simulate(ROOT / "configs" / "msd_track_cart3.yaml").design["squaring"]
    assert f"{cart3.delay_margin * 1e3:.4g}" == "17.63"
    assert f"{cart3.crossover:.4g}" == "59.44"
    assert "| 17.63 ms at 59.44 rad/s |" in flat("docs/delays.md")


def test_the_console_excerpt_is_the_golden_run():
    g = golden("msd_track_cart3")
    for name in ("README.md", "docs/getting-started.md"):
        page = text(name)
        for law in ("pseudo_inverse", "squaring", "squaring_exact"):
            row = re.search(rf"^  {law} +(\S+) +(\S+) +(\S+) +(\S+)  ok$", page, re.MULTILINE)
            assert row, (name, law)
            rms, u1, u2, total = row.groups()
            assert f"{g[(law, 'cart3_pos', 'rms_error')]:.4g}" == rms
            assert f"{g[(law, 'u1', 'control_effort')]:.4g}" == u1
            assert f"{g[(law, 'u2', 'control_effort')]:.4g}" == u2
            assert f"{g[(law, 'total', 'control_effort')]:.4g}" == total


def test_the_nonlinear_tables_are_the_committed_results():
    page = text("docs/models.md")
    small = re.findall(r"^\| `?(aircraft_nonlinear_\w+_small)?`? ?\| ([\w-]+) \| ([\d.e-]+) rad "
                       r"\| ([\d.e-]+) rad \| ([\d.]+) % \|$", page, re.MULTILINE)
    assert len(small) == 6
    config = None
    for name, law, linear, nonlinear, pct in small:
        config = name or config
        g = golden(config)
        key = "pseudo_inverse" if law == "pseudo-inverse" else law
        value = g[(key, "gamma_fp", "rms_error")]
        assert printed(value, nonlinear), (config, law)
        assert printed(100 * abs(value - float(linear)) / float(linear), pct) or \
            abs(100 * abs(value - float(linear)) / float(linear) - float(pct)) < 0.06
        assert g[(key, "total", "diverged")] == 0.0
    for config, law, when in (("aircraft_nonlinear_flight_path", "pseudo_inverse", "0.815"),
                              ("aircraft_nonlinear_gust", "pseudo_inverse", "0.816")):
        g = golden(config)
        assert f"stopped at {when} s" in page
        assert printed(g[(law, "total", "divergence_time")], when)
        assert g[(law, "total", "left_data_range")] == 1.0


def test_the_readme_links_point_at_files():
    readme = text("README.md")
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", readme)
    assert len(links) > 10
    missing = [link for link in links if not link.startswith(("http:", "https:"))
               and not (ROOT / link).exists()]
    assert not missing, missing


# The numbers of docs/realistic.md (issue 27): (run, controller, variable, metric, shown).
REALISTIC_CELLS = [
    ("aircraft_flight_path", "squaring", "gamma_fp", "rms_error", "0.04803 rad"),
    ("aircraft_flight_path", "squaring", "elevator", "peak_input", "2.716e4 rad"),
    ("realistic_flight_path", "squaring", "gamma_fp", "rms_error", "0.000776 rad"),
    ("realistic_flight_path", "squaring", "elevator", "peak_input", "0.0784 rad"),
    ("realistic_flight_path", "squaring_thesis_design", "gamma_fp", "rms_error", "0.1493 rad"),
    ("realistic_flight_path", "squaring_thesis_design", "elevator", "peak_input",
     "1.843e4 rad"),
    ("realistic_nonlinear_flight_path", "squaring_thesis_design", "total", "divergence_time",
     "t = 2.62 s"),
    ("realistic_nonlinear_flight_path", "squaring_thesis_design", "elevator", "peak_input",
     "7.029e4 rad"),
    ("realistic_nonlinear_flight_path", "squaring", "gamma_fp", "rms_error", "0.001091 rad"),
    ("realistic_nonlinear_flight_path", "squaring", "elevator", "peak_input", "0.0853 rad"),
    ("aircraft_flight_path", "pseudo_inverse", "total", "control_effort", "747.4"),
    ("aircraft_flight_path", "squaring", "total", "control_effort", "51.32"),
    ("aircraft_flight_path", "pseudo_inverse", "gamma_fp", "rms_error", "11.81 rad"),
    ("realistic_flight_path", "pseudo_inverse", "total", "control_effort", "27.31"),
    ("realistic_flight_path", "squaring", "total", "control_effort", "0.267"),
    ("realistic_flight_path", "pseudo_inverse", "gamma_fp", "rms_error", "0.05412 rad"),
    ("realistic_nonlinear_flight_path", "pseudo_inverse", "total", "control_effort", "0.04578"),
    ("realistic_nonlinear_flight_path", "squaring", "total", "control_effort", "0.07571"),
    ("realistic_nonlinear_flight_path", "pseudo_inverse", "gamma_fp", "rms_error", "0.0243 rad"),
    ("aircraft_gust", "squaring", "gamma_fp", "rms_error", "0.04793 rad"),
    ("realistic_gust", "squaring_flight_path_design", "gamma_fp", "rms_error", "0.4594 rad"),
    ("realistic_gust", "squaring_flight_path_design", "total", "control_effort", "77.77"),
    ("realistic_gust", "squaring", "gamma_fp", "rms_error", "0.01038 rad"),
    ("realistic_nonlinear_gust", "squaring", "gamma_fp", "rms_error", "0.002288 rad"),
    ("aircraft_throttle_only", "squaring", "gamma_fp", "rms_error", "0.03375 rad"),
    ("aircraft_throttle_only", "squaring", "throttle", "peak_input", "3.16e5"),
    ("realistic_throttle_only", "squaring", "gamma_fp", "rms_error", "0.03747 rad"),
    ("realistic_throttle_only", "squaring", "throttle", "peak_input", "1.741"),
    ("realistic_nonlinear_throttle_only", "squaring", "gamma_fp", "rms_error", "0.05955 rad"),
    ("realistic_nonlinear_throttle_only", "squaring", "throttle", "peak_input", "2.285"),
    ("realistic_throttle_only", "squaring_sat", "gamma_fp", "rms_error", "0.05487 rad"),
    ("realistic_throttle_only", "squaring_sat_conditional", "gamma_fp", "rms_error",
     "0.04587 rad"),
    ("realistic_throttle_only", "squaring_sat_back", "gamma_fp", "rms_error", "0.04487 rad"),
    ("aircraft_elevator_failure", "nominal", "gamma_fp", "rms_error@after_failure",
     "0.02572 rad"),
    ("aircraft_elevator_failure", "reconfigured", "gamma_fp", "rms_error@after_failure",
     "0.02795 rad"),
    ("aircraft_elevator_failure", "throttle_only", "gamma_fp", "rms_error@after_failure",
     "0.03393 rad"),
    ("realistic_elevator_failure", "nominal", "gamma_fp", "rms_error@after_failure",
     "0.04557 rad"),
    ("realistic_elevator_failure", "reconfigured", "gamma_fp", "rms_error@after_failure",
     "0.04567 rad"),
    ("realistic_elevator_failure", "throttle_only", "gamma_fp", "rms_error@after_failure",
     "0.08099 rad"),
    ("realistic_elevator_failure", "nominal", "gamma_fp", "rms_error@before_failure",
     "0.0008018 rad"),
    ("realistic_nonlinear_elevator_failure", "nominal", "gamma_fp", "rms_error@after_failure",
     "0.04111 rad"),
    ("realistic_nonlinear_elevator_failure", "reconfigured", "gamma_fp",
     "rms_error@after_failure", "0.05011 rad"),
    ("realistic_nonlinear_elevator_failure", "throttle_only", "gamma_fp",
     "rms_error@after_failure", "0.04474 rad"),
]


@pytest.mark.parametrize("run, controller, variable, metric, shown", REALISTIC_CELLS)
def test_the_realistic_claims_are_the_committed_results(run, controller, variable, metric,
                                                        shown):
    page = flat("docs/realistic.md")
    assert f"`{run}`" in page and shown in page, (run, shown)
    number = shown.split()[-2] if shown.startswith("t = ") else shown.split()[0]
    assert printed(golden(run)[(controller, variable, metric)], number), (run, controller)


def test_the_realistic_percentages_and_ratios_are_the_committed_results():
    page = flat("docs/realistic.md")
    amplitude = 0.05236
    for run, controller, shown in (("realistic_flight_path", "squaring", "1.5 %"),
                                   ("realistic_nonlinear_flight_path", "squaring", "2.1 %"),
                                   ("realistic_throttle_only", "squaring", "72 %"),
                                   ("realistic_nonlinear_throttle_only", "squaring", "114 %")):
        value = golden(run)[(controller, "gamma_fp", "rms_error")] / amplitude
        assert f"| {shown} |" in page and printed(100 * value, shown.split()[0]), run
    fp = golden("aircraft_flight_path")
    assert "| 4.8 % |" in page and printed(100 * fp[("squaring", "gamma_fp", "rms_error")], "4.8")
    to = golden("aircraft_throttle_only")
    assert "| 3.4 % |" in page and printed(100 * to[("squaring", "gamma_fp", "rms_error")], "3.4")
    nl = golden("realistic_nonlinear_flight_path")
    ratio = nl[("pseudo_inverse", "gamma_fp", "rms_error")] / nl[("squaring", "gamma_fp",
                                                                   "rms_error")]
    assert "tracks 22× worse" in page and round(ratio) == 22
    gust = golden("realistic_gust")[("squaring", "gamma_fp", "rms_error")] / amplitude
    assert "within 20 % of the amplitude" in page and gust < 0.2
    # the thesis's design at 3 deg
    fp = golden("realistic_flight_path")
    assert "| 285 % |" in page and printed(
        100 * fp[("squaring_thesis_design", "gamma_fp", "rms_error")] / amplitude, "285")


def test_the_realistic_map_statements_are_the_committed_maps():
    page = flat("docs/realistic.md")
    path = ROOT / "results" / "sweeps" / "realistic_flight_path_amplitude" / "map.csv"
    rows = list(csv.DictReader(path.open(encoding="utf-8")))
    cls = {(r["controller"], float(r["scale"]), float(r["weight"])): r["class"] for r in rows}
    assert "only up to 1.8 times the realistic amplitude (5.4°)" in page
    tracking = {k for k, v in cls.items() if v.startswith("tracks")}
    assert {(k[1], k[2]) for k in tracking} == {(1.0, 3e7), (1.80385708176, 3e7)}
    assert "at the thesis's 1 rad none tracks" in page
    assert not any(k[1] > 3 for k in tracking)
    assert cls[("squaring", 1.0, 3e7)] == "tracks, saturated"
    assert all(cls[(c, 1.0, 3e7)] == "tracks, linear" for c in (
        "squaring_sat", "squaring_sat_conditional", "squaring_sat_back"))


def test_the_realistic_gust_map_statement_is_the_committed_map():
    page = flat("docs/realistic.md")
    path = ROOT / "results" / "sweeps" / "realistic_gust_amplitude" / "map.csv"
    rows = [r for r in csv.DictReader(path.open(encoding="utf-8"))
            if r["controller"] == "squaring" and float(r["weight"]) == 3.981e5]
    tracks = sorted(float(r["scale"]) for r in rows if r["class"].startswith("tracks"))
    assert "tracks from 1.8 to 10.6 times" in page
    assert [f"{s:.3g}" for s in tracks] == ["1.8", "3.25", "5.87", "10.6"]
    at_one = next(r for r in rows if float(r["scale"]) == 1.0)
    assert "(0.28)" in page and printed(float(at_one["nrms_error"]), "0.28")


def test_the_realistic_nonlinear_map_statement_is_the_committed_map():
    page = flat("docs/realistic.md")
    path = ROOT / "results" / "sweeps" / "realistic_nonlinear_flight_path_amplitude" / "map.csv"
    rows = list(csv.DictReader(path.open(encoding="utf-8")))
    assert "from 5.87 times (17.6°) on every law takes the aircraft out of its tables" in page
    assert all(r["class"] == "diverged" for r in rows if float(r["scale"]) > 5)
    assert all(r["class"] == "diverged" for r in rows
               if r["controller"] == "squaring_thesis_design")
    soft = {f"{float(r['scale']):.3g}": r for r in rows
            if r["controller"] == "squaring" and float(r["weight"]) == 1e5}
    assert "tracks up to 3.25 times (9.8°) at about 0.17" in page
    assert soft["3.25"]["class"].startswith("tracks") and printed(
        float(soft["3.25"]["nrms_error"]), "0.17")
    tuned = {f"{float(r['scale']):.3g}": r["class"] for r in rows
             if r["controller"] == "squaring" and float(r["weight"]) == 3e7}
    assert "The retuned weight tracks at 3° only" in page
    assert tuned["1"].startswith("tracks") and not tuned["1.8"].startswith("tracks")
