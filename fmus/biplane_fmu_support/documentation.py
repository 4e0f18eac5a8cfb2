"""The documentation page of an FMU, generated from its block at build time.

``documentation/index.html`` (FMI 2.0's entry point) and ``documentation/README.md`` list every
variable (name, causality, type, unit, default, range, description) from the same
:func:`.variables.variable_specs` the slave registers, and quote the block's ``equations``. The
range column shows the ranges of inputs and parameters (with the FMI ``min``/``max`` written for
a strict bound); the default of an output is its value at the defaults, marked "calculated" when
it depends on parameters, inputs or the start time (:mod:`.initial`, as in the model
description).
"""
from __future__ import annotations

import html
import inspect
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .initial import initial_analysis
from .slave import DEFAULT_START_TIME, DEFAULT_STEP_SIZE, DEFAULT_STOP_TIME
from .variables import VarSpec, variable_specs

if TYPE_CHECKING:
    from components.block import Block


def initial_outputs(block_class: type[Block]) -> list[float]:
    """Outputs of a default block initialised with the input starts at t = 0.

    They are the start values of the FMU's exact outputs; for the calculated ones, their values at
    the defaults.
    """
    return list(initial_analysis(block_class).values)


def _rows(block_class: type[Block]) -> list[tuple[VarSpec, str]]:
    specs = variable_specs(block_class)
    analysis = initial_analysis(block_class)
    rows = []
    for s in specs:
        if s.causality == "output":
            assert s.index is not None       # an output element has its flat position
            start = _fmt(analysis.values[s.index])
            if analysis.calculated(s.index):
                start += " (calculated)"
        else:
            start = _fmt(s.start)
        rows.append((s, start))
    return rows


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _range(s: VarSpec) -> str:
    """The allowed range, plus the FMI ``min``/``max`` where a bound is strict."""
    text = s.range_text
    fmi = []
    if text.startswith("(") and s.minimum is not None:
        fmi.append(f"min = {s.minimum!r}")
    if text.endswith(")") and s.maximum is not None:
        fmi.append(f"max = {s.maximum!r}")
    return f"{text} (FMI {', '.join(fmi)})" if fmi else text


def _notes(block_class: type[Block]) -> list[str]:
    """Paragraphs on initial values, ranges, the default experiment and errors (plain text)."""
    return [
        "Outputs marked calculated depend on parameters, inputs or the start time at "
        "initialisation: they have no start value in the model description; fmi2GetReal gives "
        "them in initialisation mode, and ModelStructure/InitialUnknowns lists what they depend "
        "on (found by perturbation at build time). The other outputs are exact: their start "
        "value is their initial value whatever the parameters and inputs.",
        "Inputs and parameters carry min and max from the ranges shown. FMI's min and max are "
        "inclusive: for a strict bound the FMU writes the nearest double inside it, and for a "
        "bound > 0 the smallest positive normal double, 2.2250738585072014e-308. A value "
        "outside its range is an error naming the FMU, the instance, the variable, the value "
        "and the range: for a parameter when entering or exiting initialisation mode, for an "
        "input when exiting initialisation mode or at the next step.",
        f"Default experiment: {DEFAULT_START_TIME!r} s to {DEFAULT_STOP_TIME!r} s, step "
        f"{DEFAULT_STEP_SIZE!r} s (the default scenario). Errors: a call that is refused or "
        f"fails returns fmi2Error with one log line saying why (status Error, shown by every "
        f"host whether or not logging is on).",
    ]


def markdown(block_class: type[Block], stamp: dict[str, Any]) -> str:
    """README.md of the FMU."""
    doc = inspect.cleandoc(block_class.__doc__ or "")
    lines = [
        f"# {block_class.model_name}",
        "",
        doc,
        "",
        f"FMI 2.0 co-simulation FMU built with pythonfmu from `components` "
        f"{stamp.get('components_version')} (source digest `{stamp.get('components_digest')}`, "
        f"support digest `{stamp.get('support_digest')}`, built {stamp.get('build_time')}).",
        "The FMU needs a CPython 3.10+ and its standard library only (no numpy or other "
        "package); it carries `components`, its wrapper and pythonfmu in `resources/`.",
        "",
        "Inputs are held over each communication step (zero-order hold); the block is integrated "
        f"by RK4 with sub-steps of at most `max_step`. Direct feedthrough outputs: "
        f"{', '.join(sorted(block_class.feedthrough_signals())) or 'none'}.",
        "",
        *[line for note in _notes(block_class) for line in (note, "")],
        "## Variables",
        "",
        *variables_table(block_class),
    ]
    equations = inspect.cleandoc(block_class.equations or "")
    lines += ["", "## Equations", "", "```text", equations, "```", ""]
    return "\n".join(lines)


def variables_table(block_class: type[Block]) -> list[str]:
    """The block's FMI variables as a markdown table, the rows of the FMU's documentation page.

    The columns are name, causality, type, unit, default, range, description.
    """
    lines = ["| name | causality | type | unit | default | range | description |",
             "|---|---|---|---|---|---|---|"]
    for s, start in _rows(block_class):
        desc = s.description.replace("|", "\\|")
        lines.append(f"| `{s.name}` | {s.causality} | {s.kind} | {s.unit or '1'} | "
                     f"{start} | {_range(s)} | {desc} |")
    return lines


def html_page(block_class: type[Block], stamp: dict[str, Any]) -> str:
    """index.html of the FMU (the same content as README.md)."""
    e = html.escape
    rows = "\n".join(
        f"<tr><td><code>{e(s.name)}</code></td><td>{s.causality}</td><td>{s.kind}</td>"
        f"<td>{e(s.unit or '1')}</td><td>{e(start)}</td><td>{e(_range(s))}</td>"
        f"<td>{e(s.description)}</td></tr>"
        for s, start in _rows(block_class))
    notes = "\n".join(f"<p>{e(n)}</p>" for n in _notes(block_class))
    feedthrough = ", ".join(sorted(block_class.feedthrough_signals())) or "none"
    return f"""<!DOCTYPE html>
<html lang="en">
<head><meta charset="utf-8"><title>{e(block_class.model_name)}</title>
<style>body{{font-family:sans-serif;max-width:70em;margin:2em auto}}
table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:2px 6px;text-align:left}}
pre{{background:#f6f6f6;padding:1em;overflow-x:auto}}</style></head>
<body>
<h1>{e(block_class.model_name)}</h1>
<pre>{e(inspect.cleandoc(block_class.__doc__ or ''))}</pre>
<p>FMI 2.0 co-simulation FMU built with pythonfmu from <code>components</code>
{e(str(stamp.get('components_version')))} (source digest
<code>{e(str(stamp.get('components_digest')))}</code>, support digest
<code>{e(str(stamp.get('support_digest')))}</code>, built {e(str(stamp.get('build_time')))}).
The FMU needs a CPython 3.10+ and its standard library only. Inputs are held over each
communication step; the block is integrated by RK4 with sub-steps of at most
<code>max_step</code>. Direct feedthrough outputs: {e(feedthrough)}.</p>
{notes}
<h2>Variables</h2>
<table>
<tr><th>name</th><th>causality</th><th>type</th><th>unit</th><th>default</th><th>range</th>
<th>description</th></tr>
{rows}
</table>
<h2>Equations</h2>
<pre>{e(inspect.cleandoc(block_class.equations or ''))}</pre>
</body>
</html>
"""


def write_documentation(block_class: type[Block], stamp: dict[str, Any], folder: Path) -> Path:
    """Write index.html and README.md for ``block_class`` into ``folder``; returns it."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "index.html").write_text(html_page(block_class, stamp), encoding="utf-8")
    (folder / "README.md").write_text(markdown(block_class, stamp), encoding="utf-8")
    return folder
