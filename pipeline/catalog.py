"""The config catalogue: every option of the swappable groups with its one-line description,
listed from `conf/` itself.

    python -m pipeline.catalog                    # print the catalogue (markdown)
    python -m pipeline.catalog --write README.md  # refresh the README's block in place

An option is a `conf/<group>/<name>.yaml`; its description is the first comment line of the
file (a `# @package` directive does not count). `render()` returns the markdown list;
`update_readme(path)` replaces (with the compact form, one line a group) what lies between the `<!-- config-groups:start -->` and
`<!-- config-groups:end -->` markers of `path` with it, atomically (`pipeline.io`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.io import write_text_atomic

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"
GROUPS = (
    "planner",
    "planner/optimizer",
    "planner/dynamics",
    "planner/cost",
    "planner/cost/terms",
    "planner/terminal_value",
    "predictor",
    "scenario",
    "experiment",
    "configuration",
)
START = "<!-- config-groups:start -->"
END = "<!-- config-groups:end -->"


class CatalogError(ValueError):
    """A config file without a description, or a README without (well-placed) markers."""


def description(path: Path) -> str:
    """The first comment line of the YAML file `path`, without its `#`; a `# @package`
    directive is skipped. Raises CatalogError when the file does not start with a comment."""
    for line in path.read_text().splitlines():
        stripped = line.strip()
        if not stripped:
            continue
        if not stripped.startswith("#"):
            break
        text = stripped.lstrip("#").strip()
        if text.startswith("@package"):
            continue
        if text:
            return text
    raise CatalogError(f"{path}: no leading comment line to describe the option")


def options(group: str, conf_dir: Path = CONF_DIR) -> list[tuple[str, str]]:
    """(name, description) of every option of `group`, by name."""
    return [(p.stem, description(p)) for p in sorted((conf_dir / group).glob("*.yaml"))]


def render(conf_dir: Path = CONF_DIR, *, compact: bool = False) -> str:
    """The catalogue as a markdown list: one item per group, one sub-item per option with its
    description (`compact`: one line per group naming its options, the README's block). Ends
    with a newline."""
    lines = []
    for group in GROUPS:
        if compact:
            lines.append(f"- `{group}`: " + ", ".join(f"`{name}`" for name, _ in options(group, conf_dir)))
            continue
        lines.append(f"- `{group}`")
        lines.extend(f"  - `{name}`: {text}" for name, text in options(group, conf_dir))
    return "\n".join(lines) + "\n"


def replace_block(text: str, block: str) -> str:
    """`text` with what lies between the markers replaced by `block` (the markers kept, each
    on its own line)."""
    if text.count(START) != 1 or text.count(END) != 1:
        raise CatalogError(f"expected one {START} and one {END} marker")
    head, rest = text.split(START)
    if END in head:
        raise CatalogError(f"{END} comes before {START}")
    _, tail = rest.split(END)
    return f"{head}{START}\n{block}{END}{tail}"


def block_of(text: str) -> str | None:
    """What lies between the markers of `text` (None without them), as `replace_block` writes it."""
    if START not in text or END not in text.split(START, 1)[-1]:
        return None
    return text.split(START, 1)[1].split(END, 1)[0].removeprefix("\n")


def update_readme(path: Path | str, conf_dir: Path = CONF_DIR) -> bool:
    """Replace the catalogue block of `path` with `render(compact=True)`, atomically; True when it changed."""
    path = Path(path)
    text = path.read_text()
    new = replace_block(text, render(conf_dir, compact=True))
    if new == text:
        return False
    write_text_atomic(path, new)
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipeline.catalog", description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", type=Path, metavar="README", help="replace the block between the markers of this file")
    args = parser.parse_args(argv)
    try:
        if args.write is None:
            print(render(), end="")
        else:
            changed = update_readme(args.write)
            print(f"{args.write}: {'updated' if changed else 'already current'}")
    except (CatalogError, OSError) as err:
        parser.exit(1, f"error: {err}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
