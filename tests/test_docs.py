"""The front door holds: every relative link (and image) in README.md and docs/*.md resolves to a
file, and an anchor (`page.md#heading`, `#heading`) to a heading of that page; every `manip ...`
command quoted in README.md, in a code span or a code block, parses with the CLI's own parser
(`manip.cli.build_parser`), names an experiment that exists with `--set` fields it has, and
every subcommand of the parser is shown in README.md. Each checker is also run on a broken
example, so that a test that cannot fail does not pass for one that works."""
from __future__ import annotations

import contextlib
import io
import re
import shlex
from pathlib import Path

import pytest

from manip.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

# Placeholders a quoted command may use, each replaced by a stand-in word before it is parsed.
# A whole word is replaced, never part of one (so `--seed S` takes 3, `runs/gs` stays).
STAND_INS = {
    "RUN": "runs/gating-somatic",        # a run folder
    "RUNS...": "runs/gating-somatic",    # one or more run folders
    "DIR": "runs/out",                   # an output folder
    "EXPERIMENT": "gating-somatic",      # an experiment's name
    "FILE.py:CLASS": "examples/rls.py:RLS",  # a Python file and an estimator class in it
    "FIELD=VALUE": "seeds=2",            # a config field and its value
    "S": "3", "N": "4", "T": "10",       # a seed, a count, a time [s]
}


# ---------------------------------------------------------------- Markdown

FENCE = re.compile(r"^```.*?^```[^\n]*$", re.S | re.M)
SPAN = re.compile(r"(`+)(.+?)\1", re.S)
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)", re.S)


def split_code(text: str) -> tuple[str, list[str]]:
    """(the text outside code blocks, the lines of its code blocks): fenced blocks, and indented
    blocks (4 spaces, after a blank line or another code line; a wrapped line of a list item
    that follows text is prose)."""
    code = [line for block in FENCE.findall(text) for line in block.split("\n")[1:-1]]
    prose, in_code, prev_blank = [], False, True
    for line in FENCE.sub("", text).split("\n"):
        if not line.strip():
            prev_blank = True
            prose.append(line)
        elif line.startswith("    ") and (prev_blank or in_code):
            in_code = True
            code.append(line)
        else:
            in_code = prev_blank = False
            prose.append(line)
    return "\n".join(prose), code


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: its text (a link's text, code without its backticks), lower
    case, everything but letters, digits, '_', '-' and spaces dropped, spaces turned into '-'."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading).strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every heading's anchor in a Markdown text (repeated headings get -1, -2, ... as on GitHub)."""
    seen: dict[str, int] = {}
    out = set()
    for m in re.finditer(r"^#{1,6}\s+(.+?)\s*#*\s*$", split_code(text)[0], re.M):
        s = slug(m.group(1))
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.add(s if n == 0 else f"{s}-{n}")
    return out


def link_failures(page: Path) -> list[str]:
    """Each relative link or image of ``page`` that does not resolve: 'page -> target (why)'."""
    text = page.read_text()
    bad = []
    for target in LINK.findall(SPAN.sub("", split_code(text)[0])):
        if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target):  # http:, https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            bad.append(f"{page.name} -> {target} (no such file)")
        elif anchor and dest.suffix == ".md" and anchor.lower() not in anchors(dest.read_text()):
            bad.append(f"{page.name} -> {target} (no heading with that anchor)")
    return bad


# ---------------------------------------------------------------- commands

def quoted_commands(text: str) -> list[str]:
    """Every `manip ...` command in a code block or a code span of a Markdown text (blocks
    first), a span's line breaks as spaces; a comment after '#' stays (shlex drops it)."""
    prose, code = split_code(text)
    cmds = [line.strip() for line in code if line.strip().startswith("manip ")]
    spans = (" ".join(m.group(2).split()) for m in SPAN.finditer(prose))
    return cmds + [s for s in spans if s.startswith("manip ")]


def _words(cmd: str) -> list[str]:
    return [STAND_INS.get(w, w) for w in shlex.split(cmd, comments=True)[1:]]


def command_failures(cmds: list[str]) -> list[str]:
    """Each command that does not parse, names an unknown experiment or field, or a missing
    estimator file: 'command: why'."""
    from manip.errors import InputError
    from manip.study.experiments import configure

    parser, bad = build_parser(), []
    for cmd in cmds:
        try:
            words = _words(cmd)
            with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
                args = parser.parse_args(words)
            if args.command in ("train", "sweep") and getattr(args, "experiment", None):
                configure(args.experiment, args.set or (), args.seeds, args.seed, args.sim_seconds)
            if args.command == "ladder" and not (ROOT / args.estimator.rpartition(":")[0]).is_file():
                raise InputError(f"no file {args.estimator.rpartition(':')[0]}")
        except (SystemExit, InputError, ValueError) as exc:
            bad.append(f"{cmd}: {exc}")
    return bad


def subcommands() -> set[str]:
    parser = build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return set(action.choices)


# ---------------------------------------------------------------- tests

@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    assert link_failures(page) == []


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_link_to_a_python_file(page):
    # modules are named in code spans, so that no link breaks when a file moves
    targets = LINK.findall(SPAN.sub("", split_code(page.read_text())[0]))
    assert [t for t in targets if t.split("#")[0].endswith(".py")] == []


def test_the_docs_are_there():
    names = {p.name for p in PAGES}
    assert len(names - {"README.md"}) >= 5 and "architecture.md" in names and "README.md" in names
    assert len((ROOT / "README.md").read_text().splitlines()) <= 250


def test_every_quoted_command_in_the_readme_parses():
    cmds = quoted_commands((ROOT / "README.md").read_text())
    assert len(cmds) >= 15, cmds  # the "Using it" block alone has 12
    assert command_failures(cmds) == []


def test_the_readme_shows_every_subcommand():
    shown = {_words(c)[0] for c in quoted_commands((ROOT / "README.md").read_text()) if _words(c)}
    assert subcommands() - shown == set()


def test_the_checkers_catch_what_they_are_for(tmp_path):
    # a misspelled subcommand, an unknown option, an unknown experiment, an unknown --set field,
    # a missing estimator file: each fails; the same commands spelled right pass
    wrong = ["manip trian gating-somatic", "manip train gating-somatic --seedz 3", "manip train gating-somatik",
             "manip train gating-somatic --set sigmaa=0.8", "manip ladder examples/nothere.py:RLS"]
    assert len(command_failures(wrong)) == len(wrong)
    assert command_failures(["manip train gating-somatic --seed S --set sigma=0.8", "manip eval RUN --objects unknown",
                             "manip ladder FILE.py:CLASS  # a comment", "manip report RUNS... --out DIR"]) == []
    # quoted in a span (over a line break) and in an indented block, not in prose
    text = "Run `manip\nbench --json` and\n\n    manip verify   # eqns\n\nnot manip plot.\n"
    assert quoted_commands(text) == ["manip verify   # eqns", "manip bench --json"]
    # a missing file, a missing heading; links inside code do not count
    (tmp_path / "other.md").write_text("# Title\n\n## Scheme 1, gating network (Sections 4.1–4.4)\n\n"
                                       "## Ψ and `the` arm\n")
    page = tmp_path / "page.md"
    page.write_text("[a](other.md#scheme-1-gating-network-sections-4144) [b](other.md#ψ-and-the-arm) [c](#here)\n"
                    "# Here\n\n[x](missing.md) [y](other.md#nowhere) ![z](pic.png)\n\n`[w](gone.md)`\n\n"
                    "    [v](gone-too.md)\n")
    assert link_failures(page) == ["page.md -> missing.md (no such file)",
                                   "page.md -> other.md#nowhere (no heading with that anchor)",
                                   "page.md -> pic.png (no such file)"]


def test_every_page_is_in_the_index_and_the_readme_links_the_index():
    # a page no index links is a page no reader finds
    index = (ROOT / "docs" / "README.md").read_text()
    linked = {t.split("#")[0] for t in LINK.findall(SPAN.sub("", split_code(index)[0]))}
    pages = {p.name for p in PAGES if p.parent.name == "docs" and p.name != "README.md"}
    assert pages - linked == set()
    assert "docs/README.md" in LINK.findall((ROOT / "README.md").read_text())
