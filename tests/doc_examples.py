"""The examples shown in README.md and docs/*.md, read from the markdown and run.

The markdown is the single source: a test runs the text of the examples as it
stands in the file and compares what the commands print with the output shown
under them.

Which blocks are checked, and how, is said by an HTML comment on the line
above a fenced block (invisible when rendered)::

    <!-- check: session=fit-bench; rtol=1e-3; expensive -->

* ``session=NAME`` (required): the blocks of one session run in document order
  in one temporary working folder, so that a later block reads what an earlier
  one wrote (``predict`` after ``fit``).
* ``rtol=R``: relative tolerance for the numbers of this block's output.
  Default 0: a number must equal the shown one to the digits shown (within half
  a unit of its last shown digit), which it also may always do.
* ``free=REGEX``: numbers inside a match of REGEX in a shown line are not
  compared (machine-dependent step counts). Durations (``12.3 s``) and rates
  (``30.10 scenarios/s``) are never compared.
* ``expensive``: the session takes minutes; its test is marked ``expensive``.
* ``file=PATH``: the block is an input file; it is written to PATH.
* ``output``: the block is what the preceding ``python`` block of the session prints.

A ``python`` block is run as a script; any other checked block holds shell
commands, each on a line starting with ``$ `` (continued while its quotes are
open or a line ends with ``\\``) and followed by the output it prints (stdout
and stderr together). In shown output a line ``...`` stands for any run of
lines, including none. A command whose shown output has a line starting with
``error:`` must exit non-zero; any other command must exit with 0.

The working folder holds ``sweeps`` (the repository's) and ``../shared/data``
(the shared data beside the repository), as a clone beside the data has them;
``hydrajax`` is the package's CLI and ``python`` the interpreter running the tests.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

from hydrajax.kernel.program_cache import FOLDER_VARIABLE

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO / ".." / "shared" / "data"
DOCUMENTS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]

NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")
# Machine-dependent in every block: durations [s] and rates [scenarios/s].
ALWAYS_FREE = (r"\d+(?:\.\d+)? s\b", r"\d+(?:\.\d+)? scenarios/s")
_FENCE = re.compile(r"^```(\S*)\s*$")
_CHECK = re.compile(r"^<!--\s*check:(.*)-->\s*$")
_PROMPT = "$ "
_KEYS = {"session", "rtol", "free", "expensive", "file", "output"}


@dataclasses.dataclass(frozen=True)
class Block:
    """One fenced block of a markdown file."""

    document: Path
    line: int  # 1-based line of the opening fence
    info: str  # the fence's info string: "console", "python", "toml", ""
    text: str
    check: dict | None  # the parsed check comment, None without one
    followed_by: str  # the first paragraph after the block (check comments removed)

    @property
    def where(self) -> str:
        return f"{self.document.name}:{self.line}"

    @property
    def rtol(self) -> float:
        return float(self.check.get("rtol", 0.0))

    @property
    def free(self) -> tuple[str, ...]:
        extra = self.check.get("free")
        return ALWAYS_FREE + ((extra,) if extra else ())


def parse_check(text: str, where: str) -> dict:
    """``session=a; rtol=1e-6; expensive`` -> dict (flags map to True)."""
    check = {}
    for item in filter(None, (part.strip() for part in text.split(";"))):
        key, sep, value = item.partition("=")
        key = key.strip()
        if key not in _KEYS:
            raise ValueError(f"{where}: unknown check key {key!r} (expected one of {sorted(_KEYS)})")
        check[key] = value.strip() if sep else True
    if "session" not in check:
        raise ValueError(f"{where}: check comment without session=NAME")
    return check


def read_blocks(document: Path) -> list[Block]:
    """Every fenced block of ``document`` with its check comment, in order."""
    lines = document.read_text(encoding="utf-8").splitlines()
    raw = []  # (fence line index, info, body, check)
    i = 0
    while i < len(lines):
        fence = _FENCE.match(lines[i])
        if not fence:
            i += 1
            continue
        start = i
        i += 1
        while i < len(lines) and lines[i].strip() != "```":
            i += 1
        body = "\n".join(lines[start + 1:i])
        above = start - 1
        while above >= 0 and not lines[above].strip():
            above -= 1
        comment = _CHECK.match(lines[above]) if above >= 0 else None
        where = f"{document.name}:{start + 1}"
        check = parse_check(comment.group(1), where) if comment else None
        raw.append((start, i, fence.group(1), body, check))
        i += 1
    blocks = []
    for n, (start, end, info, body, check) in enumerate(raw):
        following_end = raw[n + 1][0] if n + 1 < len(raw) else len(lines)
        between = strip_comments("\n".join(lines[end + 1:following_end])).strip()
        blocks.append(Block(document, start + 1, info, body, check, between.split("\n\n")[0]))
    return blocks


def indented_commands(document: Path) -> list[str]:
    """``FILE:LINE`` of ``$ `` commands in indented (unfenced) code blocks.

    Such blocks cannot carry a check comment; an example with output must be fenced.
    """
    found, fenced = [], False
    for n, line in enumerate(document.read_text(encoding="utf-8").splitlines(), 1):
        if _FENCE.match(line) or (fenced and line.strip() == "```"):
            fenced = not fenced
        elif not fenced and re.match(r"^ {4,}\$ ", line):
            found.append(f"{document.name}:{n}")
    return found


def shows_output(block: Block) -> bool:
    """Whether ``block`` shows what something prints (such blocks must be checked).

    Shell blocks with a ``$ `` command followed by lines that are not commands,
    and ``python`` blocks followed by a paragraph that says what they print.
    """
    if block.info == "python":
        return bool(re.search(r"\bprints?\b", block.followed_by))
    if block.info not in ("", "console", "bash", "sh", "shell"):
        return False
    return any(command_output for _, command_output in split_commands(block.text))


def strip_comments(markdown: str) -> str:
    return re.sub(r"<!--.*?-->", "", markdown, flags=re.S)


def split_commands(text: str) -> list[tuple[str, list[str]]]:
    """``$ `` commands of a shell block and the output lines shown under each."""
    pairs: list[tuple[str, list[str]]] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        if not lines[i].startswith(_PROMPT):
            if pairs:
                pairs[-1][1].append(lines[i])
            i += 1
            continue
        command = lines[i][len(_PROMPT):]
        while not _complete(command) and i + 1 < len(lines):
            i += 1
            command += "\n" + lines[i]
        pairs.append((command, []))
        i += 1
    return pairs


def _complete(command: str) -> bool:
    if command.endswith("\\"):
        return False
    try:
        shlex.split(command, comments=True)
    except ValueError:  # an open quote
        return False
    return True


# ---------------------------------------------------------------- comparison
def _tolerance(shown: str, rtol: float) -> float:
    mantissa, _, exponent = shown.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    last_digit = 10.0 ** (int(exponent or 0) - decimals)
    return max(0.5 * last_digit, rtol * abs(float(shown)))


def line_matches(shown: str, actual: str, rtol: float, free=ALWAYS_FREE) -> bool:
    """Same text between the numbers; each number within its tolerance."""
    shown_text, actual_text = NUMBER.split(shown), NUMBER.split(actual)
    if shown_text != actual_text:
        return False
    free_spans = [m.span() for pattern in free for m in re.finditer(pattern, shown)]
    for s, a in zip(NUMBER.finditer(shown), NUMBER.finditer(actual)):
        if any(lo <= s.start() and s.end() <= hi for lo, hi in free_spans):
            continue
        expected, value = float(s.group()), float(a.group())
        if not math.isclose(value, expected, rel_tol=0.0, abs_tol=_tolerance(s.group(), rtol)):
            return False
    return True


def output_matches(shown: list[str], actual: list[str], rtol: float, free=ALWAYS_FREE) -> bool:
    """Line-by-line match; a shown ``...`` line matches any run of actual lines."""
    shown = _trim(shown)
    actual = _trim(actual)
    memo: dict[tuple[int, int], bool] = {}

    def match(i: int, j: int) -> bool:
        if (i, j) not in memo:
            if i == len(shown):
                memo[i, j] = j == len(actual)
            elif shown[i].strip() == "...":
                memo[i, j] = any(match(i + 1, k) for k in range(j, len(actual) + 1))
            else:
                memo[i, j] = (j < len(actual) and line_matches(shown[i], actual[j], rtol, free)
                              and match(i + 1, j + 1))
        return memo[i, j]

    return match(0, 0)


def _trim(lines: list[str]) -> list[str]:
    lines = [line.rstrip() for line in lines]
    while lines and not lines[-1]:
        lines.pop()
    return lines


# ---------------------------------------------------------------- running
def sessions() -> dict[str, list[Block]]:
    """Checked blocks grouped by ``DOCUMENT::session``, in document order."""
    grouped: dict[str, list[Block]] = {}
    for document in DOCUMENTS:
        for block in read_blocks(document):
            if block.check is not None:
                grouped.setdefault(f"{document.name}::{block.check['session']}", []).append(block)
    return grouped


def prepare_workdir(tmp: Path) -> tuple[Path, dict]:
    """A working folder laid out like a clone beside the shared data; the environment."""
    work = tmp / "hydrajax"
    work.mkdir()
    (work / "sweeps").symlink_to(REPO / "sweeps", target_is_directory=True)
    (tmp / "shared").mkdir()
    (tmp / "shared" / "data").symlink_to(SHARED_DATA.resolve(), target_is_directory=True)
    bin_dir = tmp / "bin"
    bin_dir.mkdir()
    for name, command in (("python", f'"{sys.executable}"'),
                          ("hydrajax", f'"{sys.executable}" -m hydrajax.faces.cli')):
        script = bin_dir / name
        script.write_text(f'#!/bin/sh\nexec {command} "$@"\n')
        script.chmod(0o755)
    env = dict(os.environ)
    env["PATH"] = f"{bin_dir}{os.pathsep}{env.get('PATH', '')}"
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    env["PYTHONUNBUFFERED"] = "1"  # stdout and stderr interleaved as printed
    env["MPLBACKEND"] = "Agg"
    env.pop("XLA_FLAGS", None)
    # an empty program cache, as a new user has: the shown outputs are first runs
    env[FOLDER_VARIABLE] = str(tmp / "cache")
    return work, env


@dataclasses.dataclass
class Ran:
    """One command or snippet as run: what was shown, what it printed, how long it took."""

    block: Block
    command: str
    shown: list[str]
    printed: list[str]
    returncode: int
    wall_s: float

    def problem(self) -> str | None:
        expect_error = any(line.startswith("error:") for line in self.shown)
        if (self.returncode != 0) != expect_error:
            return (f"exit status {self.returncode} ("
                    f"{'an error' if expect_error else 'success'} expected)")
        if not output_matches(self.shown, self.printed, self.block.rtol, self.block.free):
            diff = difflib.unified_diff(_trim(self.shown), _trim(self.printed),
                                        "shown", "printed", lineterm="")
            return ("printed output differs from the shown one "
                    f"(rtol {self.block.rtol:g}; free: {', '.join(self.block.free)}):\n"
                    + "\n".join(diff))
        return None

    def report(self) -> str:
        problem = self.problem()
        return f"{self.block.where} [{self.wall_s:.1f} s] $ {self.command}\n  " + (
            "ok" if problem is None else problem.replace("\n", "\n  "))


def run_session(blocks: list[Block], tmp: Path, timeout_s: float) -> list[Ran]:
    """Run the blocks of one session in order in a fresh working folder."""
    work, env = prepare_workdir(tmp)
    ran: list[Ran] = []
    snippet: tuple[Block, subprocess.CompletedProcess, float] | None = None
    for n, block in enumerate(blocks):
        if "file" in block.check:
            path = work / block.check["file"]
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(block.text + "\n", encoding="utf-8")
        elif block.info == "python":
            script = tmp / f"snippet_{n}.py"
            script.write_text(block.text + "\n", encoding="utf-8")
            start = time.perf_counter()
            done = _run([sys.executable, str(script)], work, env, timeout_s)
            snippet = (block, done, time.perf_counter() - start)
        elif "output" in block.check:
            if snippet is None:
                raise ValueError(f"{block.where}: an output block without a python block before it")
            code, done, wall_s = snippet
            ran.append(Ran(dataclasses.replace(code, check=block.check), "python <snippet>",
                           block.text.splitlines(), done.stdout.splitlines(), done.returncode, wall_s))
            snippet = None
        else:
            for command, shown in split_commands(block.text):
                start = time.perf_counter()
                done = _run(["bash", "-c", command], work, env, timeout_s)
                ran.append(Ran(block, command, shown, done.stdout.splitlines(), done.returncode,
                               time.perf_counter() - start))
    if snippet is not None:
        raise ValueError(f"{snippet[0].where}: a checked python block without an output block")
    return ran


def _run(argv, cwd, env, timeout_s) -> subprocess.CompletedProcess:
    return subprocess.run(argv, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, timeout=timeout_s)
