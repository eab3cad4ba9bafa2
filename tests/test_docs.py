"""The README stays a short user's document whose links lead somewhere."""

import re
from pathlib import Path

from sphinx.cmd.build import build_main

ROOT = Path(__file__).parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "benchmarks" / "README.md"]


def test_readme_is_short_and_starts_with_the_two_commands():
    text = (ROOT / "README.md").read_text()
    assert len(text) < 10_000
    block = text.split("```bash\n", 1)[1].split("```", 1)[0].splitlines()
    assert block == [
        "pip install torch==2.13.0 -e . && python -m sb3_dcpu",
        'pip install torch==2.13.0 -e ".[tests]" && python -m pytest',
    ]


def test_relative_links_lead_to_files():
    for page in PAGES:
        for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", page.read_text()):
            assert (page.parent / target).exists(), f"{page.relative_to(ROOT)} links to a missing {target}"


def test_the_sphinx_site_builds_with_warnings_as_errors(tmp_path):
    assert build_main(["-W", "-q", "-b", "html", str(ROOT / "docs"), str(tmp_path)]) == 0
    api = (tmp_path / "api.html").read_text()
    assert "act_with_planner" in api and "resume" in api  # autodoc read the docstrings
