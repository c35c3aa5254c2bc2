"""The README front page and the docs/ pages: every relative link points at a file that
exists, and every #anchor at a heading of its page; the front page stays short."""

import re
from pathlib import Path

from infra.paths import ROOT

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "ARCHITECTURE.md"]


def _slug(heading: str) -> str:
    text = heading.lstrip("#").strip().lower().replace("`", "")
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    out, fence = set(), False
    for line in page.read_text().splitlines():
        fence ^= line.startswith("```")
        if not fence and re.match(r"#{1,6} ", line):
            out.add(_slug(line))
    return out


def test_every_link_of_the_documentation_resolves():
    bad = []
    for page in PAGES:
        for target in re.findall(r"\]\(([^)\s]+)\)", page.read_text()):
            if target.startswith(("http://", "https://", "mailto:")):
                continue
            path, _, anchor = target.partition("#")
            file = page if not path else page.parent / path
            if not file.exists():
                bad.append(f"{page.name}: {target} (no such file)")
            elif anchor and file.suffix == ".md" and anchor not in _anchors(file):
                bad.append(f"{page.name}: {target} (no such heading)")
    assert bad == []


def test_the_front_page_is_short_and_links_every_docs_page():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 150
    for page in (ROOT / "docs").glob("*.md"):
        assert f"docs/{page.name}" in readme, page.name


def test_make_help_names_every_target_and_profile():
    import re
    import subprocess
    import tomllib

    from infra.paths import ROOT

    text = (ROOT / "Makefile").read_text()
    targets = set(re.findall(r"^([a-z][a-z-]*):", text, re.M)) - {"help"}
    shown = subprocess.run(["make", "--no-print-directory", "help"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout
    named = set(re.findall(r"\b([a-z][a-z-]*)\b", " ".join(
        line.split(" - ")[0] for line in shown.splitlines())))
    assert targets <= named, targets - named
    profiles = tomllib.loads((ROOT / "profiles.toml").read_text())
    assert all(p in shown for p in profiles)
