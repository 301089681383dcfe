"""Every relative link of the README and docs/ leads to a file that exists, and to a heading in it."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"\]\(([^)\s]+)\)")


def _anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    headings = (m.group(1) for line in path.read_text().splitlines() if (m := re.match(r"#+ (.+)", line)))
    return {_anchor(h) for h in headings}


def test_the_anchor_rule_matches_githubs() -> None:
    assert _anchor("The settle after a touchdown, and a side-shuffle's reach (2026-12-21, fifth session)") == (
        "the-settle-after-a-touchdown-and-a-side-shuffles-reach-2026-12-21-fifth-session"
    )
    assert _anchor("G1's steps: the lifted sole") == "g1s-steps-the-lifted-sole"


def test_every_relative_link_resolves() -> None:
    broken = []
    for document in DOCUMENTS:
        for target in LINK.findall(document.read_text()):
            if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
                continue
            file, _, anchor = target.partition("#")
            path = (document.parent / file).resolve() if file else document
            if not path.exists():
                broken.append(f"{document.name}: {target} (no such file)")
            elif anchor and path.suffix == ".md" and anchor not in _anchors(path):
                broken.append(f"{document.name}: {target} (no such heading)")
    assert not broken, "\n".join(broken)
