"""The results pages cannot go stale: every committed page equals its rendering from the committed result file
(``redgraf_env.train.report.pages``), and so does the README's expected-cost table."""

from __future__ import annotations

from pathlib import Path

import pytest

from redgraf_env.train.report.pages import RENDERERS, render_pages

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"


def test_every_result_file_has_a_page_and_every_page_is_current():
    pages = render_pages(RESULTS, ROOT / "README.md")
    assert {p.stem for p in RESULTS.glob("*.json")} == set(RENDERERS)
    stale = [str(path.relative_to(ROOT)) for path, text in pages.items() if path.read_text() != text]
    assert not stale, f"re-render with `python scripts/render_results.py`: {stale}"


def test_every_result_records_its_provenance():
    import json

    for path in RESULTS.glob("*.json"):
        provenance = json.loads(path.read_text())["provenance"]
        assert {"command", "commit", "date", "cpu"} <= set(provenance), path.name


def test_a_result_file_without_a_renderer_is_refused(tmp_path):
    (tmp_path / "mystery.json").write_text('{"provenance": {}, "result": {}}')
    with pytest.raises(ValueError, match="no renderer"):
        render_pages(tmp_path)
