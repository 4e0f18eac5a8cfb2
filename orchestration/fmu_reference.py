"""``docs/fmus.md``: every FMU's inputs, outputs and parameters, generated from the components.

The page is made from the model registry and each block's declared signals and parameters (the
same tables as each FMU's own ``documentation/`` page), so it cannot drift from the FMUs:
``tests/orchestration/test_fmu_reference.py`` checks that the file is what this makes.

    python -m orchestration.fmu_reference > docs/fmus.md
"""
from __future__ import annotations

import inspect
import sys

from components.catalog import MODELS

from .build import _project_on_path

HEADER = """# The FMUs: inputs, outputs, parameters

Generated from the components (`python -m orchestration.fmu_reference > docs/fmus.md`; a test
checks it is current). Every FMU is built as FMI 2.0 co-simulation (`<Model>.fmu`) and, with
`biplane-cosim build --fmi 3`, as FMI 3.0 co-simulation (`<Model>_fmi3.fmu`) with the same
variables (Float64 for Real; FMI 3.0 adds the independent variable `time`); which to pick in
which tool: `docs/interop.md`. Names are structured and 1-based (`meas[1]`); "default" is the
start value (for an output: its value at the defaults, "calculated" when it depends on
parameters, inputs or the start time); ranges are those the FMU checks (FMI `min`/`max` are
written for strict bounds). `biplane-cosim inspect MODEL` shows the same for one model, each
FMU's `documentation/index.html` too, with the equations.
"""


def markdown() -> str:
    """The page, one section per model of the registry."""
    with _project_on_path():
        # importable only once _project_on_path() has put fmus/ on sys.path
        from biplane_fmu_support.documentation import variables_table
    parts = [HEADER]
    for entry in MODELS.values():
        cls = entry.block_class()
        doc = inspect.cleandoc(cls.__doc__ or "").split("\n\n", 1)[0].replace("\n", " ")
        parts += [f"## {entry.name} ({entry.role}: {entry.label})", "", doc, "",
                  *variables_table(cls), ""]
    return "\n".join(parts)


if __name__ == "__main__":
    sys.stdout.write(markdown())
