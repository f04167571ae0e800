"""The documentation site builds: ``mkdocs build --strict`` passes on the repository's docs/."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _mkdocs_missing() -> str | None:
    for module in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python"):
        try:
            found = importlib.util.find_spec(module) is not None
        except ModuleNotFoundError:
            found = False
        if not found:
            return module
    return None


@pytest.mark.skipif(_mkdocs_missing() is not None,
                    reason=f"the docs extra is not installed (no module {_mkdocs_missing()!r}; "
                           'pip install -e ".[docs]")')
def test_docs_site_builds_strictly(tmp_path):
    """Rule: every page, nav entry, link and API directive builds without a warning."""
    r = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        capture_output=True, text=True, cwd=ROOT,
    )
    assert r.returncode == 0, r.stderr[-4000:]
    assert (tmp_path / "site" / "index.html").exists()
    assert (tmp_path / "site" / "api" / "optimize" / "index.html").exists()


def test_every_docs_page_is_in_the_nav():
    """Rule: each Markdown file under docs/ is reachable from the site's navigation."""
    import re

    nav = (ROOT / "mkdocs.yml").read_text().split("\nnav:", 1)[1]
    listed = set(re.findall(r":\s*([\w/.-]+\.md)\s*$", nav, flags=re.M))
    pages = {p.relative_to(ROOT / "docs").as_posix() for p in (ROOT / "docs").rglob("*.md")}
    assert pages - listed == set(), f"pages not in the nav of mkdocs.yml: {sorted(pages - listed)}"


def test_readme_links_every_guide_page_of_the_site():
    """Rule: the README lists the site's pages: a link to each guide page and the API overview."""
    import re

    nav = (ROOT / "mkdocs.yml").read_text().split("\nnav:", 1)[1]
    listed = re.findall(r":\s*([\w/.-]+\.md)\s*$", nav, flags=re.M)
    guide = [p for p in listed
             if p != "index.md" and (not p.startswith("api/") or p == "api/index.md")]
    readme = (ROOT / "README.md").read_text()
    missing = [p for p in guide if f"(docs/{p})" not in readme]
    assert not missing, f"README does not link the site pages {missing}"
