"""The README is a user guide of at most 12 kB that describes what `python train.py` runs, no docs page is over
20 kB, and the docs cite only files the repository has (the site's own links and anchors: `mkdocs build --strict`
in .ci/run)."""

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
DOCS = [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]


def test_readme_is_at_most_12_kb():
    assert (REPO / "README.md").stat().st_size <= 12_000


@pytest.mark.parametrize("page", DOCS[1:], ids=lambda p: str(p.relative_to(REPO / "docs")))
def test_no_docs_page_is_over_20_kb(page):
    assert page.stat().st_size <= 20_000, f"{page.relative_to(REPO)}: split it (docs/results/ holds the studies)"


def test_the_readme_describes_the_config_python_train_py_runs():
    from ultra_spine_agents.training.config import DEFAULT_CONFIG, load_train_config

    intro = (REPO / "README.md").read_text().split("\n## ")[0]  # what a new user reads first
    cfg = load_train_config(DEFAULT_CONFIG)
    assert f"`configs/train/{DEFAULT_CONFIG.name}`" in intro
    assert f"{cfg.max_minutes:g}-minute time box" in intro
    assert f"{cfg.n_timesteps / 1e6:g} M steps" in intro
    assert f"runs/{DEFAULT_CONFIG.stem}_s0_<time>/evaluation.json" in intro


def _slug(heading: str) -> str:
    """A heading's anchor as GitHub and MkDocs' toc both make it (for the headings these docs have)."""
    return re.sub(r"[\s]+", "-", re.sub(r"[^\w\s-]", "", heading.strip().lower()))


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(REPO)))
def test_every_linked_file_exists(doc):
    text = doc.read_text()
    for target in re.findall(r"\]\(([^)\s#]+)[)#]", text):  # Markdown links and images, anchors aside
        if "://" in target:
            continue
        assert (doc.parent / target).exists(), f"{doc.name} links {target}, which does not exist"


def test_the_readmes_anchors_exist():
    """The README is read on GitHub, outside the site's strict build: its links' anchors are checked here."""
    readme = (REPO / "README.md").read_text()
    links = re.findall(r"\]\(([^)\s#]+\.md)#([^)\s]+)\)", readme)
    assert links
    for target, anchor in links:
        headings = re.findall(r"^#+ (.+)$", (REPO / target).read_text(), flags=re.M)
        assert anchor in {_slug(h) for h in headings}, f"README links {target}#{anchor}: no such heading"


def test_no_file_cites_a_file_the_repository_lacks():
    sources = [
        *DOCS,
        *REPO.glob("ultra_spine_env/**/*.py"),
        *REPO.glob("ultra_spine_env/**/*.yaml"),
        *REPO.glob("agents/**/*.py"),
        *REPO.glob("configs/**/*.yaml"),
    ]
    for path in sources:
        text = path.read_text()
        assert "DESIGN.md" not in text, path
        for cited in re.findall(r"\bdocs/[\w./-]+\.(?:md|png)\b", text):
            assert (REPO / cited).exists(), f"{path.relative_to(REPO)} cites {cited}"
