"""Execute the examples of README.md and docs/*.md, so that the documentation cannot rot.

The rule (also in docs/README.md), by the language of a fenced block:

- ``python``: executed, each block in a fresh namespace. The working directory is the
  page's own temporary directory (see ``console``), so a block can read what an earlier
  command of the same page wrote. A block fails on any exception; ``assert`` in a block is
  a check.
- ``console``: a line starting with ``$ `` is a command; the lines after it, up to the next
  command, are its expected output, compared by :func:`check_output` with what it prints
  (stdout and stderr): each line in order, numbers to 2 % or the last digit shown; a
  timing is written ``~1.5`` (any number matches) and ``...`` matches any text. Every
  page gets one temporary working directory, shared by all its blocks in page order,
  so ``armsync run`` then ``armsync report`` works. Only ``armsync ...`` and
  ``./dev armsync ...`` may appear; they run ``armsync.cli.main`` in-process, with
  ``> FILE`` redirecting stdout to a file. A command must exit 0, or with the status
  written as a trailing ``# exit N`` comment.
- ``toml``: parsed. A first line ``# file: NAME`` writes the block to NAME in the page's
  directory, at its place in the page order. A block with a sweep key (``seed``, ``seeds``,
  ``overrides``, ``grid``, ``list``, ``random``) is loaded as a sweep file
  (:func:`armsync.studies.sweep.load_sweep`), any other as a complete scenario
  (:func:`armsync.config.files.load_scenario`, so ``base = ...`` is resolved). A line
  ``# expect-error: TEXT`` inverts the check: loading must fail with TEXT in the message.
- ``bash``, ``text`` and every other language: not executed.

Each block is one test, named ``page:line-language``. Running one block alone (``-k``) first
runs the earlier blocks of its page, so the shared directory holds what it expects. A failed
block does not stop the later ones; their failure messages list it.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: Languages whose blocks are run or checked; everything else is prose.
EXECUTED = ("python", "console", "toml")
#: Top-level keys that make a TOML block a sweep file rather than a scenario.
SWEEP_KEYS = {"seed", "seeds", "overrides", "grid", "list", "random"}
_FENCE = re.compile(r"^```\s*([\w+-]*)")
_EXIT = re.compile(r"#\s*exit\s+(\d+)\s*$")


@dataclass(frozen=True)
class Block:
    """One fenced block: its page, the line of its opening fence, language and text."""

    page: str
    line: int
    lang: str
    text: str

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}-{self.lang}"


def blocks_of(path: Path) -> list[Block]:
    """The executed fenced blocks of a Markdown page, in order."""
    page = path.relative_to(ROOT).as_posix()
    out: list[Block] = []
    lang: str | None = None
    start = 0
    body: list[str] = []
    for i, line in enumerate(path.read_text("utf-8").splitlines(), start=1):
        if lang is None:
            m = _FENCE.match(line)
            if m:
                lang, start, body = m.group(1).lower(), i, []
        elif line.startswith("```"):
            if lang in EXECUTED:
                out.append(Block(page, start, lang, "\n".join(body) + "\n"))
            lang = None
        else:
            body.append(line)
    assert lang is None, f"{page}:{start}: unclosed code fence"
    return out


ALL_BLOCKS = [b for p in PAGES for b in blocks_of(p)]


@dataclass
class PageState:
    """The shared working directory of a page and how far its blocks have run."""

    directory: Path
    done: set[int] = field(default_factory=set)
    failed: dict[int, str] = field(default_factory=dict)


_STATES: dict[str, PageState] = {}


@contextlib.contextmanager
def _cwd(path: Path) -> Iterator[None]:
    old = os.getcwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(old)


_NUMBER = re.compile(r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?")
#: Relative tolerance of a number in a page's expected output against the printed one.
REL_TOL = 0.02


def _pattern(expected: str) -> tuple[re.Pattern[str], list[str]]:
    """A regex for one expected line: numbers become groups, ``~`` + number any number
    (a timing), ``...`` anything, blanks ``\\s+``."""
    parts, numbers, pos = [], [], 0
    for m in re.finditer(rf"\.\.\.|…|\s+|~?{_NUMBER.pattern}", expected):
        parts.append(re.escape(expected[pos:m.start()]))
        tok = m.group(0)
        if tok in ("...", "…"):
            parts.append(".*?")
        elif tok.startswith("~"):  # a timing: any number
            parts.append(_NUMBER.pattern)
        elif tok.isspace():
            parts.append(r"\s+")
        else:
            parts.append(f"({_NUMBER.pattern})")
            numbers.append(tok)
        pos = m.end()
    parts.append(re.escape(expected[pos:]))
    return re.compile("".join(parts)), numbers


def _close(expected: str, printed: str) -> bool:
    """Equal to ``REL_TOL``, or to one unit of the last digit the page shows."""
    e, a = float(expected), float(printed)
    mantissa = re.split(r"[eE]", expected.lstrip("+-"))[0]
    exponent = int(re.split(r"[eE]", expected)[1]) if re.search(r"[eE]", expected) else 0
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    return abs(a - e) <= max(REL_TOL * abs(e), 10.0 ** (exponent - decimals) * 1.0001)


def line_matches(expected: str, printed: str) -> bool:
    """Whether a printed line is the page's expected line (see :func:`check_output`)."""
    pattern, numbers = _pattern(expected.strip())
    m = pattern.fullmatch(printed.strip())
    return m is not None and all(_close(e, a) for e, a in zip(numbers, m.groups(),
                                                              strict=True))


def check_output(expected: list[str], printed: str, where: str) -> None:
    """The page's output lines must be printed, in order (other lines may come between).

    A number matches to ``REL_TOL`` or to the last digit shown, whichever is looser; a
    number written ``~1.5`` (a timing, which depends on the machine) matches any number;
    ``...`` matches any text; a line ``...`` stands for lines left out.
    """
    lines = [line for line in printed.splitlines() if line.strip()]
    k = 0
    for want in (w for w in expected if w.strip() and w.strip() not in ("...", "…")):
        while k < len(lines) and not line_matches(want, lines[k]):
            k += 1
        assert k < len(lines), (f"{where}: the page shows {want.strip()!r}, which the "
                                f"command does not print (it printed:\n{printed})")
        k += 1


def run_console(block: Block, where: Path) -> None:
    """Run every ``$ `` command of a console block; check its exit status and output."""
    from armsync.cli import main

    offset = 0
    lines = block.text.splitlines()
    for k, raw in enumerate(lines):
        if not raw.startswith("$ "):
            continue
        offset = block.line + 1 + k
        nxt = next((j for j in range(k + 1, len(lines)) if lines[j].startswith("$ ")),
                   len(lines))
        shown = lines[k + 1:nxt]
        line = raw[2:].strip()
        m = _EXIT.search(line)
        expected = int(m.group(1)) if m else 0
        argv = shlex.split(line, comments=True)
        if argv[:1] == ["./dev"]:
            argv = argv[1:]
        assert argv[:1] == ["armsync"], (
            f"{block.page}:{offset}: only armsync commands run in a console block; "
            f"use ```bash for {line!r}")
        target = None
        if ">" in argv:
            i = argv.index(">")
            argv, target = argv[:i] + argv[i + 2:], argv[i + 1]
        buf, err = io.StringIO(), io.StringIO()
        with _cwd(where), contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
            try:
                status = main(argv[1:])
            except SystemExit as exc:  # argparse: usage errors
                status = exc.code if isinstance(exc.code, int) else 1
        if target is not None:
            (where / target).write_text(buf.getvalue(), "utf-8")
        else:
            print(buf.getvalue(), end="")
        assert status == expected, (f"{block.page}:{offset}: {line!r} exited {status}, "
                                    f"expected {expected}")
        check_output(shown, (buf.getvalue() if target is None else "") + err.getvalue(),
                     f"{block.page}:{offset}")


def check_toml(block: Block, where: Path) -> None:
    """Parse a TOML block, write it if it names a file, and load it as scenario or sweep."""
    from armsync.config.files import load_scenario
    from armsync.studies.sweep import load_sweep

    text = block.text
    first = text.splitlines()[0] if text.strip() else ""
    m = re.match(r"#\s*file:\s*(\S+)", first)
    doc = tomllib.loads(text)  # a TOML syntax error fails here, naming the block
    name = m.group(1) if m else f"_block_{block.line}.toml"
    path = where / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, "utf-8")
    err = re.search(r"^#\s*expect-error:\s*(.+?)\s*$", text, re.M)
    loader = load_sweep if SWEEP_KEYS & set(doc) else load_scenario
    with _cwd(where):
        if err is None:
            loader(name)
        else:
            with pytest.raises(ValueError, match=re.escape(err.group(1))):
                loader(name)


def run_python(block: Block, where: Path) -> None:
    """Execute a Python block in a fresh namespace, line numbers those of the page."""
    code = compile("\n" * block.line + block.text, block.page, "exec")
    with _cwd(where):
        exec(code, {"__name__": "__docs__"})


RUNNERS = {"console": run_console, "toml": check_toml, "python": run_python}


def _state(page: str, tmp_path_factory: pytest.TempPathFactory) -> PageState:
    if page not in _STATES:
        safe = re.sub(r"\W", "_", page)
        _STATES[page] = PageState(tmp_path_factory.mktemp(safe))
    return _STATES[page]


def _attempt(block: Block, state: PageState) -> None:
    try:
        RUNNERS[block.lang](block, state.directory)
    except BaseException as exc:
        state.failed[block.line] = f"{type(exc).__name__}: {exc}"[:300]
        raise
    finally:
        state.done.add(block.line)


@pytest.mark.parametrize("block", [pytest.param(b, marks=pytest.mark.xdist_group(b.page))
                                   for b in ALL_BLOCKS], ids=[b.id for b in ALL_BLOCKS])
def test_doc_example(block: Block, tmp_path_factory: pytest.TempPathFactory) -> None:
    state = _state(block.page, tmp_path_factory)
    for earlier in (b for b in ALL_BLOCKS if b.page == block.page and b.line < block.line):
        if earlier.line not in state.done:  # selected alone: run what it builds on
            with contextlib.suppress(Exception):
                _attempt(earlier, state)
    failed_before = [f"{block.page}:{line} ({why})" for line, why in state.failed.items()]
    try:
        _attempt(block, state)
    except Exception as exc:
        if failed_before:  # the shared directory may lack what they would have written
            exc.add_note(f"earlier blocks of this page failed: {'; '.join(failed_before)}")
        raise


def test_every_page_is_linked_from_the_readme() -> None:
    readme = (ROOT / "README.md").read_text("utf-8")
    missing = [p.name for p in PAGES[1:] if f"docs/{p.name}" not in readme]
    assert not missing, f"README.md's Documentation list lacks {missing}"
