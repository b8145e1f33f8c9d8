"""No tracked file cites the team's design brief outside the repository: a user's clone does
not have it, so the design lives in docs/design.md and is cited as ``docs/design.md §N``."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# spelled with character classes so that this file does not match itself
OUTSIDE = re.compile(rb"\.\./shar[e]d|shar[e]d/DESIG[N]|\bDESIG[N]\.md")


def tracked_files() -> list[str]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True)
    return [name for name in out.stdout.decode().split("\0") if name]


def test_pattern_finds_outside_citations():
    brief, up = "DES" "IGN", "." "./shared"
    for text in (f"see {up}/{brief}.md §8", f"({brief}.md §4)", f"{up[3:]}/{brief} §7",
                 f"{up}/paper"):
        assert OUTSIDE.search(text.encode()), text
    assert not OUTSIDE.search(b"docs/design.md \xc2\xa74; the shared port set")


def test_no_tracked_file_cites_outside_the_repository():
    files = tracked_files()
    assert "docs/design.md" in files
    hits = []
    for name in files:
        path = ROOT / name
        if not path.is_file():  # deleted in the work tree, not yet committed
            continue
        for lineno, line in enumerate(path.read_bytes().splitlines(), start=1):
            if OUTSIDE.search(line):
                hits.append(f"{name}:{lineno}: {line.decode(errors='replace').strip()}")
    assert not hits, "cite docs/design.md §N instead:\n" + "\n".join(hits)


def test_design_citations_name_existing_sections():
    design = (ROOT / "docs" / "design.md").read_text()
    sections = set(re.findall(r"^#{2,3} (\d+(?:\.\d+)?)\.? ", design, re.M))
    assert {"1", "4", "6", "7.1", "9"} <= sections
    cited = re.compile(rb"docs/design\.md`?\)? \xc2\xa7(\d+(?:\.\d+)?)")
    bad = []
    for name in tracked_files():
        path = ROOT / name
        if path.is_file():
            bad += [f"{name}: §{n.decode()}" for n in cited.findall(path.read_bytes())
                    if n.decode() not in sections]
    assert not bad, "no such section in docs/design.md:\n" + "\n".join(bad)
