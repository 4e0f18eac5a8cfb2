"""One RK4 step fused with a block's derivative function, generated from its one definition.

A block whose derivative is a module-level function ``rhs(t, x, *args)`` (what
:meth:`Block.held_system <components.block.Block.held_system>` returns, with ``args`` the terms
held over a step) is integrated by :func:`rk4_fused`: one generated function per ``rhs`` and
state size that evaluates the four stages of the classical RK4 step inline, with no call, no
tuple built and unpacked per stage, and the statements of ``rhs`` that read neither ``t`` nor
``x`` (unpacking the held terms and constants) run once per step, not once per stage.

The equations stay written once, in ``rhs``, readable with their equation numbers: the step is
made from its syntax tree (``inspect.getsource``, ``ast``)::

    def rhs(t, x, held, constants):          def step(_t, _x, _h, held, constants):
        a, b = held          # prologue          a, b = held                  # once
        c = constants                            c = constants
        z1, z2 = x           # the states        _x0, _x1 = _x
        e = z1 - a                               _hh = 0.5 * _h
        return (z2 - c * e, -b * e)              e = _x0 - a                  # stage 1
                                                 _k1_0 = _x1 - c * e ...
                                                 z1 = _x0 + _hh * _k1_0       # stage 2 ...
                                                 ...
                                                 _k1_0 = _k1_0 + 2.0 * (_k2_0 + _k3_0) ...
                                                 e = z1 - a                   # stage 4
                                                 return [_x0 + _h6 * (_k1_0 + (z2 - c * e)),
                                                         ...]

Each stage is the body of ``rhs`` with the state names bound to the stage's state and its
``return`` turned into the stage's derivatives ``_k1_0`` ..: the next stage overwrites the body's
names, so that its floats are freed and reused (with every stage's names kept apart the fused
step was no faster than the calls). What else keeps it short:

- the helpers ``rhs`` calls that are marked :func:`components.inlining.inline` (one channel of a
  law, ``thrust_direction``, ``sat``) are written in (:mod:`components.inlining`), so a law is
  written once as small functions and composed in ``rhs`` without a call per stage;
- a statement of the stage body that reads neither ``t`` nor the state, directly or through a
  name the stage assigns (a helper unpacking a held tuple), is moved to the prologue;
- a derivative that ``rhs`` returns by a local name (``d1 = ...; return (d1, ...)``) is not
  copied: in stages 1-3 that name is the stage's ``_k{s}_i`` throughout the stage body (a state
  returned as it is, the plant's ``phi' = p``, is then assigned as ``_k{s}_i``), in stage 4 the
  final update reads the name itself, and a stage 4 derivative that is arithmetic only (names,
  numbers, operators: nothing called, where it is evaluated changes nothing) is written into the
  update, ``_x0 + _h6 * (_k1_0 + (a - b * e))``.

The arithmetic is that of :func:`components.rk4.rk4_step` applied to ``rhs``, operation for
operation (k1 + 2 (k2 + k3) is added before the last stage, k4 after it: the same sums in the same
order), so the results are the same to the bit (``tests/components/test_fusion.py``). The
generated code keeps the line numbers of ``rhs`` (an inlined helper's at the line of its call): a
traceback points into its source. (As the stages share names, a name that ``rhs`` reads before
any assignment on some path would read the last stage's value where ``rhs`` itself raises
``UnboundLocalError``: the tests call both.)

What ``rhs`` may contain: first the prologue (statements that read neither ``t`` nor ``x``), then
optionally the unpacking of the state into names (``z1, z2, _ = x``; ``_`` for a state not read),
then any statements without nested functions, lambdas, comprehensions, ``global``/``nonlocal``
or ``return`` except the last statement, which returns the derivatives (a tuple display of ``n``
items, or any expression giving ``n`` floats). Its state names must not be assigned to and its
local names must not be those of the prologue (``_`` excepted).
"""
from __future__ import annotations

import ast
import re
from collections.abc import Callable, Sequence
from functools import cache
from typing import Any, NoReturn

from .inlining import FORBIDDEN as _FORBIDDEN
from .inlining import (
    PREFIX,
    clone,
    compile_function,
    expand_function,
    function_tree,
    loads_and_stores,
    walk,
    without_docstring,
)
from .inlining import names as _names
from .inlining import statements as _statements
from .rk4 import rk4_step

#: Names the generated step uses for itself (and the inlined helpers' locals), not allowed in
#: ``rhs``.
_RESERVED = re.compile(rf"_(x\d*|h|hh|h6|t|t_half|t_end|k\d+_\d+)|{PREFIX}\d+_\w*")


class FusionError(ValueError):
    """``rhs`` is not of the form :func:`rk4_fused` can fuse (module documentation)."""


class _Form:
    """The parts of ``rhs`` (module documentation), checked.

    The parameters, the prologue, the state names, the names the stage body assigns and reads, and
    its line numbers.
    """

    def __init__(self, rhs: Callable[..., Sequence[float]], n: int,
                 zeros: frozenset[str] = frozenset()):
        self.rhs = rhs
        self.where = f"rk4_fused({rhs.__module__}.{rhs.__qualname__})"
        raw, self.filename = function_tree(rhs)
        self.line = raw.lineno
        a = raw.args
        if len(a.args) < 2 or a.vararg or a.kwarg or a.kwonlyargs or a.defaults \
                or a.posonlyargs or raw.decorator_list:
            self.fail("expected a plain function rhs(t, x, *args)")
        self.params = [p.arg for p in a.args]
        reserved = sorted(v for v in _names([raw], ast.Load) | _names([raw], ast.Store)
                          | set(self.params) if _RESERVED.fullmatch(v))
        if reserved:
            self.fail(f"names {reserved} are reserved for the generated step")
        self.bound = expand_function(raw, rhs.__globals__, self.where)[1]
        self._expanded = fdef = raw
        t_name, x_name = self.params[:2]
        if zeros:
            self.fold_zeros(fdef, zeros)
        body = self.body(fdef)
        k = 0          # the prologue: the leading statements that read neither t nor x
        while k < len(body) and not isinstance(body[k], ast.Return) \
                and not {t_name, x_name} & _names([body[k]], ast.Load):
            k += 1
        self.prologue, stage = body[:k], body[k:]
        if not stage or not isinstance(stage[-1], ast.Return) or stage[-1].value is None:
            self.fail("expected the derivatives returned by the last statement")
        self.states: list[str | None] = [None] * n
        first_stmt = stage[0]
        self.unpacks = (isinstance(first_stmt, ast.Assign) and len(first_stmt.targets) == 1
                        and isinstance(first_stmt.targets[0], ast.Tuple)
                        and isinstance(first_stmt.value, ast.Name)
                        and first_stmt.value.id == x_name)
        if isinstance(first_stmt, ast.Assign) and self.unpacks:
            elts = first_stmt.targets[0].elts               # type: ignore[attr-defined]
            if len(elts) != n or not all(isinstance(e, ast.Name) for e in elts):
                self.fail(f"the state unpacking has {len(elts)} targets; expected {n} names")
            self.states = [None if e.id == "_" else e.id for e in elts]
        self.skip = k + self.unpacks              # statements before the stage body
        self.hoisted = self.invariant(body[self.skip:])
        self.prologue += [body[self.skip + i] for i in self.hoisted]
        self.check(self.stage_body(body), set(self.params) | _names(self.prologue, ast.Store))

    def invariant(self, stage: list[ast.stmt]) -> list[int]:
        """Indices of the assignments of the stage body that are the same at every stage.

        They read neither the time nor the state, directly or through a name assigned in the stage,
        and assign names assigned nowhere else and not read before: the same value at every stage,
        computed once per step with the prologue (such as a helper's unpacking of a held tuple).
        """
        variant = {*self.params[:2], *(v for v in self.states if v is not None)}
        counts: dict[str, int] = {}
        for node in walk(stage):
            if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                counts[node.id] = counts.get(node.id, 0) + 1
        read: set[str] = set()
        hoisted = []
        for i, stmt in enumerate(stage[:-1]):
            loads, stores = loads_and_stores([stmt])
            if isinstance(stmt, ast.Assign) and not loads & variant and not stores & read \
                    and all(counts[v] == 1 for v in stores):
                hoisted.append(i)
            else:
                variant |= stores
            read |= loads
        return hoisted

    def stage_body(self, body: list[ast.stmt]) -> list[ast.stmt]:
        """The statements of one stage in ``body`` (a parse of ``rhs``).

        They are those after the prologue and the state's unpacking, without the hoisted ones.
        """
        skip = set(self.hoisted)
        return [stmt for i, stmt in enumerate(body[self.skip:]) if i not in skip]

    def check(self, stage: list[ast.stmt], outer: set[str]) -> None:
        for sub in walk(stage):
            if isinstance(sub, _FORBIDDEN) and sub is not stage[-1]:
                self.fail(f"line {getattr(sub, 'lineno', '?')}: {type(sub).__name__} is not "
                          f"allowed in the stage body")
        stored, self.loaded = _names(stage, ast.Store), _names(stage, ast.Load)
        if self.params[1] in self.loaded | stored:
            self.fail(f"the state '{self.params[1]}' is read other than by unpacking it")
        states = {v for v in self.states if v is not None}
        if stored & states:
            self.fail(f"state names {sorted(stored & states)} are assigned")
        if stored & outer - {"_"}:
            self.fail(f"names {sorted(stored & outer - {'_'})} of the prologue or parameters "
                      f"are assigned in the stage body")
        self.local = stored | states

    def fold_zeros(self, fdef: ast.FunctionDef, zeros: frozenset[str]) -> None:
        """Leave out the products with ``zeros``, names the prologue assigns that are 0.0.

        Each must be assigned once, by a statement that reads neither ``t`` nor ``x`` (the
        unpacking of a constant argument); every later load becomes 0.0, a product with it 0.0,
        and a sum or difference with 0.0 its other term: the law with those terms dropped.
        """
        body = fdef.body
        stored = [v for stmt in body for v in sorted(_names([stmt], ast.Store))]
        early = {v for stmt in body if not set(self.params[:2]) & _names([stmt], ast.Load)
                 for v in _names([stmt], ast.Store)}
        bad = sorted(z for z in zeros if stored.count(z) != 1 or z not in early)
        if bad:
            self.fail(f"zero constants {bad} are not names the prologue assigns once")
        folder = _FoldZeros(zeros)
        for i, stmt in enumerate(body):
            if not zeros & _names([stmt], ast.Store):
                body[i] = ast.fix_missing_locations(folder.visit(stmt))

    def fail(self, message: str) -> NoReturn:
        raise FusionError(f"{self.where}: {message}")

    def parse(self) -> ast.FunctionDef:
        """A fresh tree of ``rhs`` at its line numbers, with the helpers it calls written in.

        See :mod:`components.inlining`; the helpers are expanded once and copied for each use.
        """
        return clone(self._expanded)

    @staticmethod
    def body(fdef: ast.FunctionDef) -> list[ast.stmt]:
        return without_docstring(list(fdef.body))


class _FoldZeros(ast.NodeTransformer):
    """Loads of the zero names as 0.0; products with 0.0 dropped, sums with it their term."""

    def __init__(self, zeros: frozenset[str]):
        self.zeros = zeros

    def visit_Name(self, node: ast.Name) -> ast.expr:
        if isinstance(node.ctx, ast.Load) and node.id in self.zeros:
            return ast.copy_location(ast.Constant(0.0), node)
        return node

    def visit_BinOp(self, node: ast.BinOp) -> ast.expr:
        self.generic_visit(node)
        left, right, op = node.left, node.right, node.op
        if isinstance(op, ast.Mult) and (_zero(left) and _pure(right)
                                         or _zero(right) and _pure(left)):
            return ast.copy_location(ast.Constant(0.0), node)
        if isinstance(op, (ast.Add, ast.Sub)) and _zero(right):
            return left
        if isinstance(op, ast.Add) and _zero(left):
            return right
        return node


def _zero(node: ast.expr) -> bool:
    return isinstance(node, ast.Constant) and node.value == 0.0 and type(node.value) is float


def _pure(node: ast.expr) -> bool:
    """Whether ``node`` is arithmetic on names and numbers only.

    That is, nothing called, looked up or indexed, so that where it is evaluated changes nothing but
    the time.
    """
    return all(isinstance(n, (ast.Name, ast.Constant, ast.BinOp, ast.UnaryOp, ast.operator,
                              ast.unaryop, ast.Load)) for n in walk([node]))


def _stage(form: _Form, s: int, k_refs: list[list[str]], out: list[ast.stmt]) -> list[str]:
    """Append stage ``s`` (1-4) of the step to ``out``; return how the next stages read it.

    The stage is its state from the last stage's derivatives ``k_refs[-1]``, the stage body and its
    derivatives; the next stages read them as a name, a float literal or, from stage 4, a
    parenthesised expression.
    """
    n, line = len(form.states), form.line
    mapping = {form.params[0]: ("_t", "_t_half", "_t_half", "_t_end")[s - 1]}
    if s == 1:
        mapping.update({name: f"_x{i}" for i, name in enumerate(form.states) if name})
    stage = form.stage_body(form.body(form.parse()))
    value = stage[-1].value                                       # type: ignore[attr-defined]
    tuple_form = isinstance(value, ast.Tuple) and not any(isinstance(e, ast.Starred)
                                                          for e in value.elts)
    if tuple_form and s < 4:
        # a derivative returned by a local name: the name is the stage's _k{s}_i in this
        # stage (the value is kept for the next stages with no copy); in stage 4 the
        # name is read as it is
        for i, e in enumerate(value.elts):
            if isinstance(e, ast.Name) and e.id in form.local and e.id not in mapping:
                mapping[e.id] = f"_k{s}_{i}"
    inputs = []
    if s > 1:
        h = "_h" if s == 4 else "_hh"
        inputs += [f"{mapping.get(name, name)} = _x{i} + {h} * {k_refs[-1][i]}"
                   for i, name in enumerate(form.states) if name is not None]
    if s == 4:            # k1 + 2 (k2 + k3): three stages' derivatives freed before the last
        a, b, c = k_refs
        inputs += [f"_k1_{i} = {a[i]} + 2.0 * ({b[i]} + {c[i]})" for i in range(n)]
        k_refs[0] = [f"_k1_{i}" for i in range(n)]
    if inputs:
        out += _statements("; ".join(inputs), line)
    for sub in walk(stage):
        if isinstance(sub, ast.Name) and sub.id in mapping:
            sub.id = mapping[sub.id]
    out += stage[:-1]
    return _derivatives(form, s, value, tuple_form, out)


def _derivatives(form: _Form, s: int, value: ast.expr, tuple_form: bool,
                 out: list[ast.stmt]) -> list[str]:
    """How the next stages read the derivatives ``value`` that stage ``s`` returns.

    What computes those that need it is appended to ``out``.
    """
    n = len(form.states)
    if not tuple_form:                         # any other sequence of n derivatives
        refs = [f"_k{s}_{i}" for i in range(n)]
        out.append(ast.copy_location(ast.Assign(
            targets=[ast.Tuple([ast.Name(r, ast.Store()) for r in refs], ast.Store())],
            value=value), value))
        return refs
    elts = value.elts                                            # type: ignore[attr-defined]
    if len(elts) != n:
        form.fail(f"{len(elts)} derivatives returned; expected {n}")
    refs = []
    for i, e in enumerate(elts):
        # a name not overwritten by the next stages, a float, or (stage 4) arithmetic
        # added into the new state where it is: read there; anything else computed (and a
        # name returned twice, here another derivative's _k{s}_j, copied: k1 + 2 (k2 + k3)
        # overwrites _k1_j)
        if isinstance(e, ast.Name):
            other = e.id.startswith(f"_k{s}_") and e.id != f"_k{s}_{i}"
            read = not other and (s == 4 or e.id not in form.local)
        else:
            read = isinstance(e, ast.Constant) and isinstance(e.value, float)
        if read:
            refs.append(ast.unparse(e))
        elif s == 4 and _pure(e):
            refs.append(f"({ast.unparse(e)})")
        else:
            out.append(ast.copy_location(ast.Assign(
                targets=[ast.Name(f"_k{s}_{i}", ast.Store())], value=e), e))
            refs.append(f"_k{s}_{i}")
    return refs


@cache
def rk4_fused(rhs: Callable[..., Sequence[float]], n: int,
              zeros: frozenset[str] = frozenset()) -> Callable[..., list[float]]:
    """The classical RK4 step of ``x' = rhs(t, x, *args)`` fused with ``rhs`` (module doc).

    Parameters
    ----------
    rhs : function
        A module-level ``rhs(t, x, *args)`` of the form the module documentation describes.
    n : int
        The number of states.
    zeros : frozenset of str, optional
        Names ``rhs`` assigns in its prologue (from a constant argument) that are 0.0 for the
        caller: their products are left out of the step (:meth:`_Form.fold_zeros`). The
        numbers are those of ``rhs`` whenever its terms are finite, but for the sign of a zero.

    Returns
    -------
    function
        ``step(t, x, h, *args)``, the state at ``t + h`` as a list: the numbers of
        ``rk4_step(lambda t, x: rhs(t, x, *args), t, x, h)``, to the bit. Made once per
        ``rhs`` and ``n``; when the source of ``rhs`` is not available, that unfused call.

    Raises
    ------
    FusionError
        ``rhs`` is not of the fusable form (a helper it calls that cannot be inlined:
        :class:`components.inlining.InlineError`).
    """
    if n < 1:
        raise FusionError(f"rk4_fused: {n} states; expected at least 1")
    try:
        form = _Form(rhs, n, zeros)
    except (OSError, TypeError):
        return _unfused(rhs, n)
    extra = form.params[2:]
    head = [f"_x0, {', '.join(f'_x{i}' for i in range(1, n))}, = _x" if n > 1 else "_x0, = _x",
            "_hh = 0.5 * _h"]
    if form.params[0] in form.loaded:
        head += ["_t_half = _t + _hh", "_t_end = _t + _h"]
    out: list[ast.stmt] = list(form.prologue) + _statements("; ".join(head), form.line)
    k_refs: list[list[str]] = []
    for s in range(1, 5):
        k_refs.append(_stage(form, s, k_refs, out))
    new = ", ".join(f"_x{i} + _h6 * ({k_refs[0][i]} + {k_refs[3][i]})" for i in range(n))
    out += _statements(f"_h6 = _h / 6.0; return [{new}]", form.line)
    name = f"rk4_fused_{rhs.__name__}_{n}" + "".join(f"_{z}0" for z in sorted(zeros))
    func = _statements(f"def {name}(_t, _x, _h{''.join(', ' + p for p in extra)}): pass",
                       form.line)[0]
    assert isinstance(func, ast.FunctionDef)
    func.body = out
    step = compile_function(func, form.filename, rhs.__globals__, form.bound)
    step.__doc__ = f"RK4 step over {n} states fused with {rhs.__qualname__} (components.fusion)."
    return step


def _unfused(rhs: Callable[..., Sequence[float]], n: int) -> Callable[..., list[float]]:
    """The step :func:`rk4_fused` makes, as a call of ``rhs`` per stage (no source)."""

    def step(t: float, x: Sequence[float], h: float, *args: Any) -> list[float]:
        return rk4_step(lambda t, x: rhs(t, x, *args), t, x, h)
    return step
