"""The monolithic reference: all blocks integrated jointly as one closed-loop system, without FMI.

Every RK4 stage evaluates the outputs of all blocks in dependency order (blocks without direct
feedthrough first, then the feedthrough blocks topologically sorted), propagates them to the
connected inputs, and then evaluates all derivatives: no zero-order hold anywhere except for the
time-table inputs (held over each step) and the blocks' own sampled updates (taken at the end of
the step that reaches the sample instant, as :class:`components.stepping.BlockStepper` does).
Co-simulation with zero-order hold between units converges to this reference as its
communication step shrinks (first order).

It lives beside the paper study, not in ``components`` (which the FMUs bundle and which parses no
connection strings): it parses connections with the generic core's
:mod:`orchestration.cosim.endpoints` and holds its tables with
:class:`orchestration.cosim.scenario.TimeTable`. Plain Python: :meth:`ClosedLoop.run` returns
lists; ``numpy.asarray`` turns each into an array.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from components.block import Block, offsets

from ..cosim.endpoints import Endpoint, WiringError, parse_connection, parse_endpoint
from ..cosim.scenario import TimeTable


class ClosedLoop:
    """Blocks, connections and time tables integrated as one system.

    Parameters
    ----------
    blocks : mapping of str to Block
        Instance name -> block.
    connections : sequence of str
        ``"src.signal[i:j] -> dst.signal[k:l]"`` (see :mod:`orchestration.cosim.endpoints`).
    tables : mapping of str to sequence of (float, float), optional
        ``"instance.input[i]"`` -> (time s, value) points, held between points.
    """

    def __init__(self, blocks: Mapping[str, Block], connections: Sequence[str] = (),
                 tables: Mapping[str, Sequence[tuple[float, float]]] | None = None):
        self.names = list(blocks)
        self.blocks = [blocks[n] for n in self.names]
        self._index = {n: i for i, n in enumerate(self.names)}
        self._in_off = [offsets(b.inputs) for b in self.blocks]
        self._out_off = [offsets(b.outputs) for b in self.blocks]
        # per destination block: list of (dst input index, src block, src output index)
        self._links: list[list[tuple[int, int, int]]] = [[] for _ in self.blocks]
        driven: dict[tuple[int, int], str] = {}
        for text in connections:
            src, dst = parse_connection(text)
            sb, si = self._resolve(src, outputs=True)
            db, di = self._resolve(dst, outputs=False)
            if len(si) != len(di):
                raise WiringError(f"'{text}': {len(si)} source elements for {len(di)} destinations")
            for s, d in zip(si, di):
                if (db, d) in driven:
                    raise WiringError(f"'{text}': input element {d + 1} of '{self.names[db]}' is "
                                      f"already driven by '{driven[(db, d)]}'")
                driven[(db, d)] = text
                self._links[db].append((d, sb, s))
        self._tables: list[tuple[int, int, TimeTable]] = []
        for target, points in (tables or {}).items():
            ep = parse_endpoint(target)
            b, idx = self._resolve(ep, outputs=False)
            pts = sorted((float(t), float(v)) for t, v in points)
            if not pts:
                raise ValueError(f"time table of '{target}': needs at least one (time, value) "
                                 f"point")
            table = TimeTable(ep.instance, ep.variable, tuple(t for t, _ in pts),
                              tuple(v for _, v in pts))
            self._tables.extend((b, d, table) for d in idx)
        self.order = self._evaluation_order()

    # -- set-up ----------------------------------------------------------------------------------
    def _resolve(self, ep: Endpoint, outputs: bool) -> tuple[int, list[int]]:
        if ep.instance not in self._index:
            raise WiringError(f"'{ep}': unknown block '{ep.instance}'; blocks: "
                              f"{', '.join(self.names)}")
        b = self._index[ep.instance]
        table = self._out_off[b] if outputs else self._in_off[b]
        if ep.variable not in table:
            kind = "output" if outputs else "input"
            raise WiringError(f"'{ep}': block '{ep.instance}' has no {kind} '{ep.variable}'; "
                              f"{kind}s: {', '.join(table)}")
        sl = table[ep.variable]
        return b, [sl.start + i for i in ep.indices(sl.stop - sl.start)]

    def _evaluation_order(self) -> list[int]:
        """Blocks in an order where every feedthrough source comes before its reader.

        Only links from a feedthrough output signal (``Block.feedthrough_signals``) into a block
        with feedthrough create an ordering constraint; values of non-feedthrough outputs are
        available from the pre-pass of :meth:`_propagate`.
        """
        n = len(self.blocks)
        ft_idx = []
        for b, offs in zip(self.blocks, self._out_off):
            names = b.feedthrough_signals()
            ft_idx.append({j for name, sl in offs.items() if name in names
                           for j in range(sl.start, sl.stop)})
        deps = {i: {sb for _, sb, s in self._links[i] if s in ft_idx[sb] and sb != i}
                if ft_idx[i] else set() for i in range(n)}
        order: list[int] = []
        pending = list(range(n))
        while pending:
            ready = [i for i in pending if deps[i] <= set(order)]
            if not ready:
                loop = ", ".join(self.names[i] for i in pending)
                raise WiringError(f"algebraic loop between direct-feedthrough blocks: {loop}")
            order.extend(ready)
            pending = [i for i in pending if i not in ready]
        # blocks whose non-feedthrough outputs are read by a block evaluated before them
        position = {b: k for k, b in enumerate(order)}
        self._prepass = sorted({sb for i in range(n) for _, sb, _ in self._links[i]
                                if position[sb] > position[i]})
        return order

    # -- evaluation ------------------------------------------------------------------------------
    def _propagate(self, t: float, xs: list[list[float]],
                   us: list[list[float]]) -> list[list[float]]:
        """All outputs at (t, xs); leaves every connected input in ``us`` up to date."""
        blocks, links = self.blocks, self._links
        ys: list[list[float]] = [[] for _ in blocks]
        for i in self._prepass:   # non-feedthrough outputs are right whatever the inputs
            ys[i] = blocks[i].output(t, xs[i], us[i])
        for i in self.order:
            u = us[i]
            for d, sb, s in links[i]:
                if ys[sb]:
                    u[d] = ys[sb][s]
            ys[i] = blocks[i].output(t, xs[i], u)
        for i in self.order:
            u = us[i]
            for d, sb, s in links[i]:
                u[d] = ys[sb][s]
        return ys

    def _derivatives(self, t: float, xs: list[list[float]],
                     us: list[list[float]]) -> list[list[float]]:
        self._propagate(t, xs, us)
        return [b.derivatives(t, x, u) if x else [] for b, x, u in zip(self.blocks, xs, us)]

    def _rk4(self, t: float, xs: list[list[float]], us: list[list[float]],
             h: float) -> list[list[float]]:
        f = self._derivatives
        hh, h6 = 0.5 * h, h / 6.0

        def add(c: float, ks: list[list[float]]) -> list[list[float]]:
            return [[a + c * k for a, k in zip(x, kk)] for x, kk in zip(xs, ks)]

        k1 = f(t, xs, us)
        k2 = f(t + hh, add(hh, k1), us)
        k3 = f(t + hh, add(hh, k2), us)
        k4 = f(t + h, add(h, k3), us)
        return [b.post_step([a + h6 * (p + 2.0 * (q + r) + s) for a, p, q, r, s in zip(x, *ks)])
                if x else x
                for b, x, ks in zip(self.blocks, xs, zip(k1, k2, k3, k4))]

    def run(self, stop_time: float, step: float, record: Sequence[str] = (),
            interval: float | None = None, start_time: float = 0.0) -> dict[str, list]:
        """Integrate from ``start_time`` to ``stop_time`` with RK4 steps of ``step`` (s).

        ``record`` names outputs (``"plant.state"`` or ``"plant.state[7]"``) sampled every
        ``interval`` s (a whole multiple of ``step``; default ``step``). Returns ``"time"`` (a
        list of n floats) and one list per recorded name: n floats for one element, n rows of k
        floats for k elements (``numpy.asarray`` gives the shapes (n,) and (n, k)).
        """
        n_steps = int(round((stop_time - start_time) / step))
        if n_steps <= 0 or not math.isclose(n_steps * step, stop_time - start_time, rel_tol=1e-9):
            raise ValueError(f"closed loop: stop - start = {stop_time - start_time} s is not a "
                             f"positive whole multiple of the step {step} s")
        every = 1 if interval is None else int(round(interval / step))
        if every < 1 or not math.isclose(every * step, interval or step, rel_tol=1e-9):
            raise ValueError(f"closed loop: record interval {interval} s is not a whole multiple "
                             f"of the step {step} s")
        periods: list[int | None] = []
        for b in self.blocks:
            if b.sample_period is None:
                periods.append(None)
                continue
            k = int(round(b.sample_period / step))
            if k < 1 or not math.isclose(k * step, b.sample_period, rel_tol=1e-9):
                raise ValueError(f"closed loop: sample period {b.sample_period} s of "
                                 f"'{b.model_name}' is not a whole multiple of the step {step} s")
            periods.append(k)
        rec = [(name, *self._resolve(parse_endpoint(name), outputs=True)) for name in record]

        xs = [list(b.initial_state()) for b in self.blocks]
        us = [b.input_starts() for b in self.blocks]
        t = start_time
        self._apply_tables(t, us)
        # initialisation: inputs from the initial outputs, then each block initialised in
        # evaluation order with the outputs of the blocks initialised before it
        self._propagate(t, xs, us)
        for i in self.order:
            self._propagate(t, xs, us)
            xs[i] = list(self.blocks[i].initialize(t, xs[i], us[i]))
            if periods[i] is not None:
                xs[i] = list(self.blocks[i].sample(0, t, xs[i]))

        out: dict[str, list] = {name: [] for name, _, _ in rec}
        times: list[float] = []

        def sample_row(t_now: float) -> None:
            ys_now = self._propagate(t_now, xs, us)
            times.append(t_now)
            for name, b, idx in rec:
                yb = ys_now[b]
                out[name].append(yb[idx[0]] if len(idx) == 1 else [yb[j] for j in idx])

        sample_row(t)
        for n in range(1, n_steps + 1):
            xs = self._rk4(t, xs, us, step)
            t = start_time + n * step
            for i, period in enumerate(periods):
                if period is not None and n % period == 0:
                    xs[i] = list(self.blocks[i].sample(n // period, t, xs[i]))
            self._apply_tables(t, us)
            if n % every == 0:
                sample_row(t)
        return {"time": times, **out}

    def _apply_tables(self, t: float, us: list[list[float]]) -> None:
        for b, d, table in self._tables:
            us[b][d] = table.value(t)
