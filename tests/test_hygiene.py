"""The project speaks of itself only: no tracked file points at past work items or commits.

Two checks over `git ls-files` (skipped outside a git checkout):

- A numbered reference to a work item (an issue, session, ticket or pull request followed by its
  number) anywhere in any text file: it means nothing to a reader without the tracker, and the
  sentence should say what it refers to instead.
- A commit-hash-looking word (7-40 hex digits with at least one digit and one letter) in prose:
  Markdown files, everything under conf/, and comments and docstrings of Python, shell, YAML
  and TOML files. Code and data are not prose: golden digests in the tests, md5s in dvc.lock and
  sha256 values computed in code are legitimate hex, so hash detection never looks at them. The
  one stamped commit in prose is the `- Commit:` header line that `pipeline.reporting.results`
  writes at the top of every `docs/results/*.md` page (the commit the figures ran at); that line
  is exempt.
"""

from __future__ import annotations

import ast
import io
import re
import subprocess
import tokenize
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# "<word> <number>", "<word> #<number>", "<word>#<number>" for the words below (plurals too)
WORK_ITEM = re.compile(r"\b(?:issue|session|ticket|pull request)s?\s*#?\s*[0-9]+\b|\bPRs?\s*#?\s*[0-9]+\b", re.IGNORECASE)
# a word of 7-40 lowercase hex digits holding at least one digit and one letter
COMMIT_HASH = re.compile(r"(?<![\w-])(?=[0-9a-f]*[0-9])(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}(?![\w-])")
HASH_COMMENTS = {".sh", ".yaml", ".yml", ".toml", ".cfg", ".ini"}  # `#` starts a comment
PROSE = {".md", ".txt", ".rst"}
RESULTS_STAMP = re.compile(r"^- Commit: ")  # pipeline.reporting.results' header line


def tracked_files() -> list[str]:
    try:
        proc = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, text=True, timeout=60)
    except OSError:
        pytest.skip("git is not installed")
    if proc.returncode != 0:
        pytest.skip("not a git checkout")
    return [name for name in proc.stdout.split("\0") if name]


def read_text(root: Path, name: str) -> str | None:
    """The file's text; None for a binary, missing (deleted, not yet committed) or undecodable file."""
    try:
        data = (root / name).read_bytes()
    except OSError:
        return None
    if b"\0" in data:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def python_prose(text: str) -> list[tuple[int, str]]:
    """(line number, text) of every comment and docstring of a Python source."""
    lines: list[tuple[int, str]] = []
    source = text.splitlines()
    try:
        for tok in tokenize.generate_tokens(io.StringIO(text).readline):
            if tok.type == tokenize.COMMENT:
                lines.append((tok.start[0], tok.string))
        tree = ast.parse(text)
    except (tokenize.TokenError, SyntaxError):
        return list(enumerate(text.splitlines(), 1))  # unparsable: judge it all as prose
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                lines.extend((n, source[n - 1]) for n in range(first.lineno, first.end_lineno + 1))
    return lines


def prose_lines(name: str, text: str) -> list[tuple[int, str]]:
    """(line number, text) of the prose of `name`, where a commit hash would be a citation."""
    if not COMMIT_HASH.search(text):
        return []  # nothing to look for: skip the parsing
    suffix = Path(name).suffix
    numbered = list(enumerate(text.splitlines(), 1))
    if suffix in PROSE or name.startswith("conf/"):
        return [(n, line) for n, line in numbered if not (name.startswith("docs/results/") and RESULTS_STAMP.match(line))]
    if suffix == ".py":
        return python_prose(text)
    if suffix in HASH_COMMENTS or name.startswith(".ci/"):
        return [(n, line[line.index("#"):]) for n, line in numbered if "#" in line]
    return []


def findings(names: list[str], root: Path = REPO) -> list[str]:
    """One line per offence, `file:line: what`."""
    found = []
    for name in names:
        text = read_text(root, name)
        if text is None:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            for m in WORK_ITEM.finditer(line):
                found.append(f"{name}:{n}: work-item reference {m.group(0)!r}")
        for n, line in prose_lines(name, text):
            for m in COMMIT_HASH.finditer(line):
                found.append(f"{name}:{n}: commit-hash-like word {m.group(0)!r}")
    return found


def test_no_tracked_file_cites_work_items_or_commits():
    names = tracked_files()
    assert "README.md" in names and any(name.startswith("docs/") for name in names), "git ls-files missed the docs"
    found = findings(names)
    assert not found, "say what it is, not where it came from:\n" + "\n".join(found)


ITEM = "issue"  # spelt apart so that this file does not cite one itself
SESSION = "session"


@pytest.mark.parametrize(
    "name, text, expected",
    [
        ("pipeline/x.py", f'"""Doc."""\nx = 1  # see {ITEM} 12\n', [f"pipeline/x.py:2: work-item reference '{ITEM} 12'"]),
        ("pipeline/x.py", f'"""As in {ITEM} #10."""\n', [f"pipeline/x.py:1: work-item reference '{ITEM} #10'"]),
        ("tests/x.py", 'GOLDEN = {"a": "0/2 611e32bdf2129b65"}\n', []),  # a digest in code: not prose
        ("tests/x.py", 'def f():\n    """Recorded at fd8e046."""\n', ["tests/x.py:2: commit-hash-like word 'fd8e046'"]),
        ("conf/x.yaml", "# measured at 1bb593e\nn: 3\n", ["conf/x.yaml:1: commit-hash-like word '1bb593e'"]),
        ("scripts/x.sh", "sha=3d9b450e648a  # from 661d264\n", ["scripts/x.sh:1: commit-hash-like word '661d264'"]),
        ("dvc.lock", "md5: 3d9b450e648a635a\n", []),
        ("docs/results/x.md", "# T\n\n- Commit: 661d264abc (dirty)\n", []),
        ("docs/x.md", f"As in {SESSION} 8 (commit 661d264).\n",
         [f"docs/x.md:1: work-item reference '{SESSION} 8'", "docs/x.md:1: commit-hash-like word '661d264'"]),
        ("conf/x.yaml", "# Algorithm 1, #3; 1234567 steps; the deadbeef sentinel; start_new_session=True\n", []),
    ],
)
def test_the_checks_catch_what_they_should_and_only_that(tmp_path, name, text, expected):
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    assert findings([name], root=tmp_path) == expected
