"""Cheap checks that the docs say what is true: README commands exist and run with --help; figures quoted twice agree."""
from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from doduo.cli import build_parser, main

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"


def _command_block() -> str:
    """The fenced block of README's "## Command line" section."""
    text = README.read_text()
    assert "\n## Command line" in text, "README.md has no '## Command line' section"
    section = text.split("\n## Command line", 1)[1].split("\n## ", 1)[0]
    m = re.search(r"```[^\n]*\n(.*?)```", section, re.S)
    assert m, "README's Command line section has no fenced command block"
    return m.group(1)


def _readme_commands() -> list[str]:
    """Each line of the block that runs doduo (``doduo ...`` or ``... -m doduo ...``), comment removed."""
    lines = []
    for line in _command_block().splitlines():
        line = line.split("  #", 1)[0].strip()
        m = re.match(r"(?:doduo|.*\s-m doduo)\s+(.*)$", line)
        if m:
            lines.append(m.group(1))
    return lines


def _subcommand_path(tokens: list[str]) -> list[str]:
    """The leading tokens that name (nested) sub-commands of the real parser, e.g. ['eval', 'tapvid']."""
    parser, path = build_parser(), []
    for tok in tokens:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs or tok not in subs[0].choices:
            break
        parser = subs[0].choices[tok]
        path.append(tok)
    return path


COMMANDS = _readme_commands()


def test_readme_command_block_is_parsed():
    assert len(COMMANDS) >= 10, COMMANDS
    assert any(c.startswith("match ") for c in COMMANDS)


@pytest.mark.parametrize("line", COMMANDS)
def test_readme_command_runs_with_help(line, capsys):
    path = _subcommand_path(line.split())
    assert path, f"README lists `doduo {line}`, but {line.split()[0]!r} is not a doduo command"
    with pytest.raises(SystemExit) as exc:
        main(path + ["--help"])
    assert exc.value.code == 0
    assert f"usage: doduo {' '.join(path)}" in capsys.readouterr().out


# Figures quoted in more than one place. Each entry: a description and (file, regex with one group);
# the captured numbers must agree to the precision of the less precise quote (17.49 agrees with 17.5).
SHARED_FIGURES = [
    ("1/8-flow agreement with the official outputs (tests/test_reference_outputs.py)", [
        ("README.md", r"1/8 flow agrees\s+within\s+([0-9.]+e-\d+)"),
        ("docs/performance.md", r"largest\s+difference on the 1/8 grid\s+([0-9.]+e-\d+)"),
    ]),
    ("full-resolution flow agreement with the official outputs", [
        ("README.md", r"full-resolution\s+flow\s+within\s+([0-9.]+e-\d+)\s*px"),
        ("docs/performance.md", r"full-resolution\s+flow\s+([0-9.]+e-\d+)\s*px"),
    ]),
    ("doduo's Motorcycle EPE", [
        ("README.md", r"Middlebury Motorcycle EPE[^\n]*\|\s*\*\*([0-9.]+)\s*px\*\*\s*\|"),
        ("docs/evaluation.md", r"\n\| doduo \| ([0-9.]+) \|[^\n]*\| \d+ \|\n"),
    ]),
    ("doduo's Castle-simu delta_avg", [
        ("README.md", r"Castle-simu tracks[^\n]*\|\s*\*\*([0-9.]+)\s*%[^|\n]*\*\*\s*\|"),
        ("docs/evaluation.md", r"\n\| doduo \| [0-9.]+ \| [0-9.]+ \| ([0-9.]+) \|"),
    ]),
]


def _agree(a: str, b: str) -> bool:
    """Equal to the precision of the less precise of the two quotes."""
    def unit(s: str) -> float:
        mant, _, exp = s.lower().partition("e")
        places = len(mant.split(".")[1]) if "." in mant else 0
        return 10.0 ** (-places + (int(exp) if exp else 0))

    return abs(float(a) - float(b)) <= 0.5 * max(unit(a), unit(b)) * (1 + 1e-9)


@pytest.mark.parametrize("what,places", SHARED_FIGURES, ids=[f[0] for f in SHARED_FIGURES])
def test_figures_quoted_twice_agree(what, places):
    found = {}
    for rel, pattern in places:
        m = re.search(pattern, (ROOT / rel).read_text())
        assert m, f"{what}: not found in {rel} (pattern {pattern!r}); update the docs or this test together"
        found[rel] = m.group(1)
    values = list(found.values())
    assert all(_agree(values[0], v) for v in values[1:]), f"{what} differs between the docs: {found}"


def test_agree_rule():
    assert _agree("17.5", "17.49") and _agree("7.5e-4", "7.5e-4") and _agree("28.1", "28.1")
    assert not _agree("7.1e-4", "6.6e-4") and not _agree("17.5", "17.6") and not _agree("17.5", "17.44")


def test_pictures_linked_from_the_docs_exist():
    """Every local image in README.md and docs/*.md exists (scripts/make_pictures.py writes most of them)."""
    missing = []
    for md in [README, *sorted((ROOT / "docs").glob("*.md"))]:
        for target in re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", md.read_text()):
            if "://" not in target and not (md.parent / target).is_file():
                missing.append(f"{md.relative_to(ROOT)}: {target}")
    assert not missing, missing
