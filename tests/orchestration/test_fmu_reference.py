"""``docs/fmus.md`` is what the components make of it now (regenerate it with
``python -m orchestration.fmu_reference > docs/fmus.md``)."""
from __future__ import annotations

from pathlib import Path

from components.catalog import MODELS
from orchestration import fmu_reference

DOC = Path(__file__).resolve().parents[2] / "docs" / "fmus.md"


def test_the_fmu_reference_page_is_current():
    made = fmu_reference.markdown()
    assert DOC.read_text(encoding="utf-8") == made, (
        "docs/fmus.md is out of date: python -m orchestration.fmu_reference > docs/fmus.md")
    for name in MODELS:                                  # one section per model of the registry
        assert f"\n## {name} (" in made
    assert "| `cmd[1]` | input | Real | N |" in made     # the plant's thrust, with its unit
