"""Every ```sh, ```bash and ```python block of README.md and docs/*.md runs as pasted, and
prints what the page says it prints.

How a page tells this test about a block, in an HTML comment on the line(s) before it:

    <!-- doc-test: skip (why) -->    not run (the set-up and test commands themselves, runs
                                     that need a cluster or take minutes)
    <!-- doc-test: stop T -->        shortened: every `.venv/bin/cosim run|check|compare|
                                     bench|sweep|export` of the block gets `--stop T`
    <!-- doc-test: status N -->      the block's exit status is N (default 0)
    <!-- doc-test: fmu -->           it builds or runs FMUs (also found from its text)

A block's printed output is the ```text block that follows it, when the prose in between
says "prints" (or the plain block of a rendered table that follows it). Its lines are
matched in order against the block's stdout and stderr: `*` matches anything within a
line, a line `...` any number of lines; without a leading `...` the first line must match
the first line printed. What is printed after the last line shown is not judged (the
`results: ...` line, say). Wall times in a run's headline ("in 1.07 s (28.0x real time)") are left out of the
comparison on both sides. Blocks inside a rendered block of docs/readme_tables.py (the API
reference's signatures) are its output, not examples, and are not run.

Each page runs in a folder of its own, a copy of the checkout's layout: `.venv/bin/` is
the folder of this test's interpreter, `build/` the checkout's (the FMUs are built once),
`examples/` a copy; the blocks of one page run in order there, so a later block can read
what an earlier one wrote (the archive `cosim export` wrote, say).
"""
from __future__ import annotations

import fcntl
import os
import re
import shutil
import subprocess
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional

import pytest
from fixtures.processes import HANG  # a hang guard, never a speed limit

REPO = Path(__file__).resolve().parents[2]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
RUNNABLE = ("sh", "bash", "python")
FENCE = re.compile(r"^```([\w-]*)[^\n]*\n(.*?)^```[ \t]*$", re.S | re.M)
RENDERED = re.compile(r"<!-- table: .*?<!-- /table -->", re.S)   # docs/readme_tables.py's
DIRECTIVE = re.compile(r"<!--\s*doc-test:\s*(\w+)\s*([^>]*?)\s*-->")
# (not `compare-runs`, which runs nothing)
SHORTENED = re.compile(r"(\.venv/bin/cosim (?:run|check|compare|bench|sweep|export))(?![\w-])")
WALL = re.compile(r"in [0-9.*]+ s \([0-9.*]+x real time\)")
FMU_WORDS = ("cosim", "fmpy", "libcosim", "build/fmus", "pytest")
ABORTED = (134, 139, -6, -11)    # SIGABRT, SIGSEGV (bash's 128 + n, or the signal itself)
RETRIES = 2                      # runs more of a block whose process aborted at exit


@dataclass
class Block:
    page: Path
    line: int                      # of the opening fence
    lang: str
    code: str
    skip: Optional[str] = None     # why not run
    stop: Optional[str] = None
    status: int = 0
    fmu: bool = False
    prints: Optional[str] = None   # the expected output

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(REPO)}:{self.line}"


def blocks(page: Path, text: Optional[str] = None) -> List[Block]:
    """The runnable blocks of a page, with their directives and expected output."""
    text = page.read_text() if text is None else text
    rendered = [(m.start(), m.end()) for m in RENDERED.finditer(text)]
    fences = list(FENCE.finditer(text))
    out = []
    for i, m in enumerate(fences):
        lang = m.group(1)
        if lang not in RUNNABLE or any(a <= m.start() < b for a, b in rendered):
            continue
        before = text[fences[i - 1].end() if i else 0:m.start()]
        # the directives on the comment lines right above the fence
        lead = []
        for line in reversed(before.rstrip("\n").splitlines()):
            if not line.strip().startswith("<!--"):
                break
            lead.append(line)
        b = Block(page, text.count("\n", 0, m.start()) + 1, lang, m.group(2))
        for kind, arg in DIRECTIVE.findall("\n".join(lead)):
            if kind == "skip":
                b.skip = arg.strip("() ") or "marked skip"
            elif kind == "stop":
                b.stop = arg
            elif kind == "status":
                b.status = int(arg)
            elif kind == "fmu":
                b.fmu = True
            else:
                raise ValueError(f"{b.where}: unknown doc-test directive {kind!r}")
        b.fmu = b.fmu or any(w in b.code for w in FMU_WORDS)
        if i + 1 < len(fences) and fences[i + 1].group(1) in ("text", ""):
            between = text[m.end():fences[i + 1].start()]
            if "prints" in between and "```" not in between:
                b.prints = fences[i + 1].group(2)
        out.append(b)
    return out


def _pattern(line: str) -> re.Pattern:
    return re.compile(".*".join(re.escape(p) for p in WALL.sub("in <t>", line).split("*")))


def matches(expected: str, printed: str) -> Optional[str]:
    """None if `printed` is what `expected` says (module docstring), else what is missing."""
    want = [ln.rstrip() for ln in expected.strip("\n").splitlines()]
    got = [WALL.sub("in <t>", ln.rstrip()) for ln in printed.strip("\n").splitlines()]
    segments, current = [], []
    for ln in want:
        if ln.strip() == "...":
            segments.append(current)
            current = []
        else:
            current.append(ln)
    segments.append(current)
    pos = 0
    for k, seg in enumerate(segments):
        if not seg:
            continue
        pats = [_pattern(ln) for ln in seg]
        starts = [0] if k == 0 else range(pos, len(got) - len(seg) + 1)
        for s in starts:
            if s >= 0 and all(p.fullmatch(g) for p, g in zip(pats, got[s:s + len(seg)])) \
                    and len(got[s:s + len(seg)]) == len(seg):
                pos = s + len(seg)
                break
        else:
            return f"no match for the lines {seg!r} (from line {pos + 1} of the output)"
    return None


def shortened(code: str, stop: Optional[str]) -> str:
    return code if stop is None else SHORTENED.sub(lambda m: f"{m.group(1)} --stop {stop}", code)


def _checkout(tmp: Path) -> Path:
    """A folder laid out as the checkout, where the blocks of one page run."""
    work = tmp / "checkout"
    work.mkdir()
    if sys.prefix != sys.base_prefix:          # this interpreter's virtual environment
        (work / ".venv").symlink_to(sys.prefix, target_is_directory=True)
    else:
        (work / ".venv").mkdir()
        (work / ".venv" / "bin").symlink_to(Path(sys.executable).parent,
                                            target_is_directory=True)
    for name in ("cosim", "fmus", "benchmarks", "docs", "pyproject.toml"):
        (work / name).symlink_to(REPO / name)
    (REPO / "build").mkdir(exist_ok=True)
    (work / "build").symlink_to(REPO / "build", target_is_directory=True)
    shutil.copytree(REPO / "examples", work / "examples")
    return work


def _build_fmus_once():
    """The PythonFMU set, built into the checkout's build/fmus/ under a lock (xdist workers
    take turns; the later ones find them built)."""
    import cosim
    (REPO / "build").mkdir(exist_ok=True)  # a fresh clone has none yet
    with open(REPO / "build" / ".doc-test.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        cosim.build()


def run_block(b: Block, cwd: Path) -> Optional[str]:
    """Run one block in `cwd`; None if it exits as expected and prints what it says."""
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONUNBUFFERED="1", COLUMNS="120")
    env.pop("VIRTUAL_ENV", None)
    code = shortened(b.code, b.stop)
    if b.lang == "python":
        script = cwd / f"_block_{b.line}.py"
        # a process that loaded PythonFMU binaries can abort in dlclose at exit, after its
        # work (docs/other-tools.md): leave as a script whose exit status matters does (the
        # main process only: a sweep's worker processes import the script again)
        script.write_text(code + "\nif __name__ == '__main__':\n    import os as _os, sys as _sys"
                          "\n    _sys.stdout.flush()\n    _sys.stderr.flush()\n    _os._exit(0)\n")
        argv = [str(cwd / ".venv" / "bin" / Path(sys.executable).name), script.name]
    else:
        argv = ["bash", "-eo", "pipefail", "-c", code]
    r = subprocess.run(argv, cwd=cwd, env=env, stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True, timeout=HANG)
    for _ in range(RETRIES):
        if r.returncode not in ABORTED or r.returncode == b.status:
            break
        # a `cosim` process that ran PythonFMU FMUs can abort in the interpreter's teardown
        # after all its work ("corrupted double-linked list", SIGABRT; a few runs in a
        # hundred on a loaded machine): a fault of the command's exit, not of the page
        warnings.warn(f"{b.where}: aborted at exit ({r.returncode}); run again")
        r = subprocess.run(argv, cwd=cwd, env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, timeout=HANG)
    if r.returncode != b.status:
        return (f"{b.where}: exit status {r.returncode}, expected {b.status}\n"
                f"{code}\n--- output:\n{r.stdout[-3000:]}")
    if b.prints is not None:
        why = matches(b.prints, r.stdout)
        if why:
            return f"{b.where}: {why}\n{code}\n--- output:\n{r.stdout[-3000:]}"
    return None


def _page_param(page: Path):
    bs = blocks(page)
    marks = [pytest.mark.fmu] if any(b.fmu and not b.skip for b in bs) else []
    return pytest.param(page, marks=marks, id=str(page.relative_to(REPO)))


@pytest.mark.parametrize("page", [_page_param(p) for p in PAGES])
def test_every_block_of_the_page_runs_as_pasted(page, tmp_path):
    todo = [b for b in blocks(page) if not b.skip]
    if not todo:
        pytest.skip("no runnable block")
    if any(b.fmu for b in todo):
        _build_fmus_once()
    cwd = _checkout(tmp_path)
    failures = [why for why in (run_block(b, cwd) for b in todo) if why]
    assert not failures, "\n\n".join(failures)


# ---------------------------------------------------------------------------- the rules
def test_most_blocks_run_and_every_skip_says_why():
    every = [b for p in PAGES for b in blocks(p)]
    skipped = [b for b in every if b.skip]
    assert len(every) >= 30
    assert len(skipped) <= len(every) // 5, [b.where for b in skipped]
    assert all(len(b.skip) > 10 for b in skipped), [(b.where, b.skip) for b in skipped]


def test_blocks_call_the_virtual_environment_never_a_bare_command():
    bare = re.compile(r"(^|[;&|(]\s*|\$\()\s*(cosim|pytest|pip|python|fmpy|OMSimulator)\b")
    for p in PAGES:
        for b in blocks(p):
            if b.lang != "python":
                for ln in b.code.splitlines():
                    assert not bare.search(ln.split("#")[0]), f"{b.where}: {ln}"
        assert "OMSimulator build" not in p.read_text() and "--show-plot" not in p.read_text()


def test_the_readme_test_command_uses_xdist_after_its_marker():
    text = (REPO / "README.md").read_text()
    after = text.split("<!-- test-command", 1)[1]
    command = FENCE.search(after).group(2).strip()
    assert command.endswith(".venv/bin/python -m pytest -n auto"), command
    assert command.startswith("python3 -m venv .venv && .venv/bin/pip install -e '.[test]'")


def test_the_readme_is_a_front_page():
    text = (REPO / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    for page in PAGES[1:]:
        assert f"(docs/{page.name})" in text, f"the README's table misses {page.name}"


def test_no_page_names_an_issue_or_an_outside_design_document():
    for p in [*PAGES, REPO / "CHANGELOG.md"]:
        text = p.read_text()
        assert "DESIGN.md" not in text, p.name
        assert not re.search(r"\bissues? \d+|issue #\d+|\bissue's\b", text, re.I), p.name


def test_prose_lines_are_at_most_95_characters():
    long = []
    for p in [*PAGES, REPO / "CHANGELOG.md"]:
        fenced = False
        for n, ln in enumerate(p.read_text().splitlines(), 1):
            if ln.startswith("```"):
                fenced = not fenced
                continue
            if fenced or ln.startswith(("|", "![", "<!--")) or len(ln) <= 95:
                continue
            long.append(f"{p.relative_to(REPO)}:{n}: {len(ln)}")
    assert not long, long


# ---------------------------------------------------------------------------- the tools
def test_directives_and_expected_output_are_read_from_the_page(tmp_path):
    page = tmp_path / "p.md"
    page.write_text(
        "Intro.\n\n<!-- doc-test: stop 2 -->\n<!-- doc-test: status 1 -->\n```sh\n"
        ".venv/bin/cosim run rigid-30s --quiet\n```\n\nIt prints:\n\n```text\nA *\n```\n\n"
        "<!-- doc-test: skip (the test command itself) -->\n```bash\nls\n```\n\n"
        "```toml\nx = 1\n```\n\n```python\nprint(1)\n```\n\nNo output stated.\n\n"
        "```text\nnot an output\n```\n"
        "<!-- table: api-reference (x) -->\n```python\ncosim.run(scenario, *)\n```\n"
        "<!-- /table -->\n")
    a, b, c = blocks(page)
    assert (a.stop, a.status, a.skip, a.prints, a.fmu) == ("2", 1, None, "A *\n", True)
    assert shortened(a.code, a.stop).startswith(".venv/bin/cosim run --stop 2 rigid-30s")
    assert b.skip == "the test command itself" and b.lang == "bash" and not b.fmu
    assert c.lang == "python" and c.prints is None


def test_output_matching_fails_on_a_different_output():
    out = ("rigid-30s: completed 30 of 30 s in 1.07 s (28.0x real time); gauss-seidel\n"
           "  max force error     0.0197 N\nresults: a, b\n")
    assert matches("rigid-30s: completed 30 of 30 s in 9.99 s (1.5x real time); gauss-seidel\n"
                   "  max force error     0.0197 N\n...\n", out) is None
    assert matches("...\n  max force error     0.0* N\nresults: *\n", out) is None
    assert matches("...\n  max force error     0.0198 N\n...\n", out)          # a figure
    assert matches("  max force error     0.0197 N\n...\n", out)              # not the start
    assert matches("rigid-30s: *\n  max force error *\n", out) is None         # a prefix
    assert matches("rigid-30s: *\nresults: *\n", out)                         # in a row
    assert matches("[a]\n", "[a]\n") is None and matches("[a]\n", "a\n")      # no char classes
