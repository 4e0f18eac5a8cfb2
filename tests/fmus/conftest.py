"""Fixtures of the FMU tests: every FMU built once per session into a temporary folder."""
from __future__ import annotations

from pathlib import Path

import pytest

from components.catalog import MODELS, block_class
from fmu_host import Extracted, Logger, fmu_file
from orchestration.build import build_fmus


def _importable(model: str) -> bool:
    try:
        block_class(model)
    except (ImportError, AttributeError):
        return False
    return True


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """Folder holding the FMU of every model whose component exists (built once)."""
    out = tmp_path_factory.mktemp("fmus")
    build_fmus(out, [m for m in MODELS if _importable(m)])
    return out


@pytest.fixture(scope="session")
def extracted(fmu_dir):
    """``model -> Extracted`` (each FMU unzipped once), skipping models not built."""
    cache: dict[str, Extracted] = {}

    def get(model: str) -> Extracted:
        path = fmu_file(fmu_dir, model)
        if model not in cache:
            cache[model] = Extracted.of(path)
        return cache[model]

    return get


@pytest.fixture(params=list(MODELS))
def model(request) -> str:
    """Each model of the catalog in turn."""
    return request.param


@pytest.fixture
def logger() -> Logger:
    return Logger()
