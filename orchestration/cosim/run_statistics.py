"""The run statistics and a results folder, as text: ``run --stats`` and ``inspect DIR``.

The metadata's ``"statistics"`` (written when the run ends) describe the stepping loop: its wall
and CPU time, and per instance its steps and calls and, when the calls were timed
(``biplane-cosim run --stats``), the time in its ``fmi2SetReal``, ``fmi2DoStep`` and
``fmi2GetReal`` and their share of the loop, and the master's own time (the loop minus the
instances' calls: gathering inputs, NaN checks, recording): :func:`loop_statistics` makes
them from the stepping loop's entries, :func:`format_statistics` prints them as a table,
:func:`describe_results` a whole results folder (``biplane-cosim inspect DIR``).
"""
from __future__ import annotations

import errno
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .messages import printable
from .results_folder import CSV_NAME, METADATA_NAME, OutputError, ResultsMissing

if TYPE_CHECKING:
    from .layout import Entry


def loop_statistics(entries: Sequence[Entry], steps: int, loop_time: float, timed: bool,
                    stepping: str, recording_ns: int = 0) -> dict[str, Any]:
    """The run statistics of the stepping loop after ``steps`` base steps in ``loop_time`` s.

    Per instance (``entries``, in stepping order) its steps and calls (with ``timed``: the time in
    each kind of call, their sum and its share of the loop), and the master's own time (the loop
    minus the instances' calls, the recorders included, ``recording_ns`` of them) and share. Without
    ``timed`` only the counts and the loop time; ``stepping`` says how the loop stepped ("python",
    "native, ...").
    """
    instances: dict[str, Any] = {}
    spent = 0
    for e in entries:
        n = e.acc[3] if timed else -(-steps // e.ratio)
        has_in, has_out = e.take is not None, len(e.out) > 0
        row: dict[str, Any] = {"ratio": e.ratio, "steps": n, "calls": {
            "set_inputs": n if has_in else 0, "do_step": n,
            "get_outputs": n if has_out else 0}}
        if timed:
            set_ns, do_ns, get_ns = e.acc[:3]
            total = set_ns + do_ns + get_ns
            spent += total
            row["time_s"] = {"set_inputs": set_ns * 1e-9, "do_step": do_ns * 1e-9,
                             "get_outputs": get_ns * 1e-9, "total": total * 1e-9}
            row["share"] = total * 1e-9 / loop_time if loop_time > 0 else None
        instances[e.name] = row
    out: dict[str, Any] = {"timed_calls": timed, "steps": steps, "loop_time_s": loop_time,
                           "stepping": "python" if timed else stepping,
                           "instances": instances}
    if timed:
        own = loop_time - spent * 1e-9
        out["master"] = {"time_s": own, "share": own / loop_time if loop_time > 0 else None,
                         "recording_time_s": recording_ns * 1e-9}
    return out


def _num(x: Any, fmt: str, none: str = "-") -> str:
    return format(x, fmt) if isinstance(x, (int, float)) and not isinstance(x, bool) \
        and math.isfinite(x) else none


def format_statistics(stats: dict[str, Any], models: dict[str, str] | None = None) -> str:
    """The run statistics of ``metadata.json`` (``"statistics"``) as a text table.

    A line on the loop, then per instance its steps, the mean time per call of ``fmi2SetReal``,
    ``fmi2DoStep`` and ``fmi2GetReal`` (us), their total (s) and share of the loop, then the
    master's own time and share; ``models``: model name by instance, shown beside it.
    """
    models = models or {}
    steps, loop = stats.get("steps"), stats.get("loop_time_s")
    timed = bool(stats.get("timed_calls"))
    head = f"stepping loop: {_num(steps, 'd')} base steps in {_num(loop, '.3f')} s"
    if isinstance(steps, int) and steps > 0 and isinstance(loop, (int, float)) and loop > 0:
        head += f" ({steps / loop:,.0f} steps/s, {1e6 * loop / steps:.1f} us per base step)"
    cpu = stats.get("loop_cpu_s")
    if cpu is not None:
        head += f", CPU {_num(cpu, '.3f')} s"
    insts: dict[str, Any] = stats.get("instances") or {}
    if not isinstance(insts, dict):
        insts = {}
    names = [f"{n} ({models[n]})" if models.get(n) else n for n in insts]
    width = max([len("master (loop minus the instances)"), *map(len, names)])
    lines = [head, f"  {'instance':<{width}}  {'steps':>8}  {'set us':>8}  {'step us':>8}  "
                   f"{'get us':>8}  {'total s':>8}  {'share':>7}"]
    for label, row in zip(names, insts.values()):
        row = row if isinstance(row, dict) else {}
        calls, times = row.get("calls") or {}, row.get("time_s") or {}
        per = []
        for kind in ("set_inputs", "do_step", "get_outputs"):
            n, t = calls.get(kind), times.get(kind)
            per.append(_num(1e6 * t / n, ".2f") if n and isinstance(t, (int, float)) else "-")
        share = row.get("share")
        lines.append(f"  {label:<{width}}  {_num(row.get('steps'), 'd'):>8}  {per[0]:>8}  "
                     f"{per[1]:>8}  {per[2]:>8}  {_num(times.get('total'), '.3f'):>8}  "
                     f"{_num(100 * share if share is not None else None, '.1f') + ' %':>7}")
    master = stats.get("master")
    if timed and master:
        share = master.get("share")
        lines.append(f"  {'master (loop minus the instances)':<{width}}  {'':>8}  {'':>8}  "
                     f"{'':>8}  {'':>8}  {_num(master.get('time_s'), '.3f'):>8}  "
                     f"{_num(100 * share if share is not None else None, '.1f') + ' %':>7}")
        rec = master.get("recording_time_s")
        if rec is not None and isinstance(loop, (int, float)) and loop > 0:
            lines.append(f"  {'  of which recording':<{width}}  {'':>8}  {'':>8}  {'':>8}  "
                         f"{'':>8}  {_num(rec, '.3f'):>8}  {_num(100 * rec / loop, '.1f'):>5} %")
        own = master.get("time_s")
        if isinstance(steps, int) and steps > 0 and isinstance(own, (int, float)):
            lines.append(f"  the master's own time: {1e6 * own / steps:.2f} us per base step"
                         + (f" ({1e6 * rec / steps:.2f} us recording)"
                            if isinstance(rec, (int, float)) else ""))
    else:
        lines.append("  (calls not timed: run with --stats for the time of each call)")
    return "\n".join(lines)


def describe_results(path: str | Path) -> str:
    """What a results folder holds, from its ``metadata.json`` (``biplane-cosim inspect DIR``).

    The scenario, status, timing, the instances and the run statistics.

    Raises
    ------
    ResultsMissing
        No ``metadata.json`` in the folder.
    OutputError
        It cannot be read or is not JSON.
    """
    folder = Path(path)
    meta_path = folder / METADATA_NAME if folder.is_dir() else folder
    folder = meta_path.parent
    if not meta_path.is_file():
        raise ResultsMissing(errno.ENOENT, f"{folder} holds no results ({METADATA_NAME} is "
                                           f"missing)")
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise OutputError(errno.EINVAL, f"cannot read {meta_path}: {e}") from None
    if not isinstance(meta, dict):
        raise OutputError(errno.EINVAL, f"{meta_path} is not the metadata of a run")
    def part(key: str, kind: type) -> Any:
        value = meta.get(key)
        return value if isinstance(value, kind) else kind()

    scenario = part("scenario", dict)
    lines = [f"{folder}  (results of a run: {METADATA_NAME})"]
    if scenario.get("title") or scenario.get("file"):
        title = printable(str(scenario.get("title") or "-"), lines=False)
        lines.append(f"  {title}  (scenario {scenario.get('file') or '-'})")
    lines.append(f"  status {meta.get('status')}; backend {meta.get('backend')}, "
                 f"{meta.get('algorithm')}; {meta.get('start')} s to {meta.get('stop')} s, base "
                 f"step {meta.get('base_step')} s ({meta.get('n_steps')} steps)")
    done = f"  started {meta.get('started')}"
    if meta.get("wall_time_s") is not None:
        done += (f", wall time {_num(meta.get('wall_time_s'), '.2f')} s; "
                 f"{meta.get('steps_done')} base steps done in "
                 f"{_num(meta.get('loop_time_s'), '.2f')} s "
                 f"({_num(meta.get('steps_per_second'), ',.0f')} steps/s)")
    if meta.get("rows") is not None:
        done += f"; {meta.get('rows')} rows in {CSV_NAME}"
    lines.append(done)
    if meta.get("error"):
        lines.append("  error: " + str(meta["error"]).split("\n")[0])
    instances = part("instances", dict)
    if instances:
        lines.append("\ninstances (in stepping order: "
                     + " -> ".join(map(str, part("order", list))) + "):")
        width = max(map(len, instances))
        for name, info in instances.items():
            info = info if isinstance(info, dict) else {}
            lines.append(f"  {name:<{width}}  {info.get('model') or '-'}, step "
                         f"{info.get('step')} s, {info.get('fmu') or '(in-process)'}")
    stats = meta.get("statistics")
    lines.append("")
    if isinstance(stats, dict):
        models = {n: str(i["model"]) for n, i in instances.items()
                  if isinstance(i, dict) and i.get("model")}
        lines.append(format_statistics(stats, models))
    else:
        lines.append("no run statistics (the run ended before stepping, or was made by a "
                     "version without them)")
    return "\n".join(lines)
