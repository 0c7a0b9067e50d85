"""Every output shown in README.md and docs/*.md is what its example prints.

The examples are read from the markdown (see ``doc_examples``); each session of
blocks is one test. Sessions that take minutes are marked ``expensive``.
Set ``HYDRAJAX_DOCS_RECORD=DIR`` to keep what each session printed, with wall
times, in ``DIR/<session>.json``.
"""

import json
import os
from pathlib import Path

import pytest

import doc_examples as dx

SESSIONS = dx.sessions()


def test_every_shown_output_is_checked():
    unchecked = [block.where for document in dx.DOCUMENTS for block in dx.read_blocks(document)
                 if dx.shows_output(block) and block.check is None]
    assert not unchecked, f"blocks that show output without a check comment: {unchecked}"
    indented = [where for document in dx.DOCUMENTS for where in dx.indented_commands(document)]
    assert not indented, f"'$ ' commands in indented blocks (fence them, with a check comment): {indented}"


def test_checked_blocks_are_runnable():
    for name, blocks in SESSIONS.items():
        for block in blocks:
            if "file" in block.check or "output" in block.check or block.info == "python":
                continue
            assert dx.split_commands(block.text), f"{block.where} ({name}): no '$ ' command"


def test_shown_digits_and_wildcards():
    # a number matches to the digits shown, or to rtol; text must be identical
    assert dx.line_matches("max 0.2333 1 at", "max 0.23334 1 at", 0.0)
    assert not dx.line_matches("max 0.2333 1 at", "max 0.2334 1 at", 0.0)
    assert dx.line_matches("max 0.2333 1 at", "max 0.2334 1 at", 1e-3)
    assert not dx.line_matches("max 0.2333 1 at", "min 0.2333 1 at", 1.0)
    assert not dx.line_matches("K = 3.4768e-06", "K = 3.4768e-05", 0.0)
    assert dx.line_matches("K = 3.4768e-06", "K = 3.47684e-06", 0.0)
    assert not dx.line_matches("46 steps", "47 steps", 0.0)
    # durations and rates are never compared; free= patterns add more
    assert dx.line_matches("compile 10.8 s, run 0.5 s (30.09 scenarios/s)",
                           "compile 19.1 s, run 2.5 s (7.20 scenarios/s)", 0.0)
    assert dx.line_matches("SUCCESS 1790 steps", "SUCCESS 1836 steps", 0.0,
                           dx.ALWAYS_FREE + (r"\d+ steps",))
    # "..." stands for any run of lines, also none
    assert dx.output_matches(["a", "...", "d"], ["a", "b", "c", "d"], 0.0)
    assert dx.output_matches(["a", "...", "d"], ["a", "d"], 0.0)
    assert not dx.output_matches(["a", "...", "d"], ["a", "b", "d", "e"], 0.0)
    assert not dx.output_matches(["a", "b"], ["a"], 0.0)


def test_commands_are_split_at_prompts():
    text = ('$ python -c "\nprint(1)\nprint(2)"\n1\n2\n'
            "$ hydrajax predict m.toml \\\n      --out p.csv\nwrote p.csv (4 rows)\n$ true")
    assert dx.split_commands(text) == [('python -c "\nprint(1)\nprint(2)"', ["1", "2"]),
                                       ("hydrajax predict m.toml \\\n      --out p.csv",
                                        ["wrote p.csv (4 rows)"]),
                                       ("true", [])]


def _param(name, blocks):
    expensive = any("expensive" in block.check for block in blocks)
    return pytest.param(name, marks=[pytest.mark.expensive] if expensive else [], id=name.replace("::", ":"))


@pytest.mark.parametrize("session", [_param(n, b) for n, b in SESSIONS.items()])
def test_shown_output(session, tmp_path):
    ran = dx.run_session(SESSIONS[session], tmp_path, timeout_s=3600)
    record = os.environ.get("HYDRAJAX_DOCS_RECORD")
    if record:
        out = Path(record) / f"{session.replace('::', '__')}.json"
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps([{"where": r.block.where, "command": r.command, "report": r.report(),
                                    "wall_s": r.wall_s, "printed": r.printed} for r in ran], indent=1),
                       encoding="utf-8")
    problems = [r.report() for r in ran if r.problem() is not None]
    assert not problems, "\n\n".join(problems)


def test_blocks_and_check_comments_are_read(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("text\n\n<!-- check: session=s; rtol=1e-3; expensive -->\n```console\n$ echo 1\n1\n```\n"
                    "\n```python\nprint(2)\n```\n\nprints\n\n```\n2\n```\n", encoding="utf-8")
    console, snippet, output = dx.read_blocks(page)
    assert (console.line, console.info, console.check) == (4, "console", {"session": "s", "rtol": "1e-3",
                                                                          "expensive": True})
    assert console.rtol == 1e-3 and dx.shows_output(console)
    assert snippet.check is None and snippet.followed_by == "prints" and dx.shows_output(snippet)
    assert output.info == "" and not dx.shows_output(output)
    assert dx.indented_commands(page) == []
    page.write_text("text\n\n    $ hydrajax chart --zeta 0.6\n    zeta_h = 0.6\n", encoding="utf-8")
    assert dx.indented_commands(page) == ["page.md:3"]
    with pytest.raises(ValueError, match="unknown check key 'tol'"):
        dx.parse_check("session=s; tol=1", "page.md:1")
