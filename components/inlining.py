"""Helpers written into the code of the functions that call them, so a law is written once.

A law is written as small readable functions (``sat``, ``thrust_direction``, one channel of a
control law) marked :func:`inline`, and composed by the functions that use it: a block's
derivative ``rhs`` (fused with the RK4 step by :mod:`components.fusion`) or any other function
passed to :func:`inlined`. The generated code has every call of a marked helper replaced by the
helper's body, its parameters bound to the call's arguments and its local names renamed apart:
the same operations on the same numbers as the call, without the call::

    @inline                               # what the fused step or inlined(rhs) runs:
    def sat(s):                               a, b = x
        return min(max(s, -1.0), 1.0)         _i1_s = k * a
                                              q = min(max(_i1_s, -1.0), 1.0)
    def rhs(t, x, k):                         return (b, -q)
        a, b = x
        q = sat(k * a)        # the helper's body in place of the call, its result named q
        return (b, -q)

What a helper may be: a module-level function with positional parameters only, whose body (after
an optional docstring) is statements without nested functions, lambdas, comprehensions,
``global``/``nonlocal``, ``yield`` or ``return`` except the last statement, which returns the
result (one expression, or a tuple display of several). It may call other helpers. The names it
reads besides its parameters and locals (``math``, another function) are those of its own module:
where the function it is written into has them as other objects, or not at all, the generated
code reads them from its closure; an attribute of a module (``math.sin``) is read once, when the
code is generated.

Where a helper may be called: as the whole value of an assignment to a name or a tuple of names
(``q = sat(s)``, ``v, s = term(e, i)``), with positional arguments; a call anywhere else is
refused (:class:`InlineError`). An argument that is a name or a number not assigned to by the
helper is used in place; any other argument is evaluated first, once, into a name of its own; a
returned local name is renamed to its target, so that nothing is copied; a result assigned to
``_`` that is a local or arithmetic on names is not bound at all.
"""
from __future__ import annotations

import ast
import builtins
import inspect
import textwrap
from collections.abc import Callable, Sequence
from functools import cache
from typing import Any, TypeVar, cast

F = TypeVar("F", bound=Callable[..., Any])

#: Nodes a helper's body may not contain (besides its last statement's ``return``).
FORBIDDEN = (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef, ast.ListComp,
             ast.SetComp, ast.DictComp, ast.GeneratorExp, ast.Global, ast.Nonlocal, ast.Return,
             ast.Yield, ast.YieldFrom, ast.Await, ast.NamedExpr)

#: Prefix of the names the inlined helpers' locals get (``_i{n}_{name}``; not for user code).
PREFIX = "_i"

_MARK = "_inlined_by_fusion"


class InlineError(ValueError):
    """A helper, or a call of it, is not of the form :mod:`components.inlining` can inline."""


def inline(func: F) -> F:
    """Mark ``func`` as a helper written into the functions that call it.

    Parameters
    ----------
    func : function
        A module-level function of the form the module documentation describes.

    Returns
    -------
    function
        ``func`` itself, marked: called directly, it is the plain function.
    """
    setattr(func, _MARK, True)
    return func


def is_helper(obj: object) -> bool:
    """Whether ``obj`` is a function marked by :func:`inline`."""
    return inspect.isfunction(obj) and getattr(obj, _MARK, False) is True


def walk(nodes: Sequence[ast.AST]) -> list[ast.AST]:
    """Every node of the trees ``nodes`` (``ast.walk`` of each, as one list: faster)."""
    out: list[ast.AST] = []
    todo = list(nodes)
    AST = ast.AST
    while todo:
        node = todo.pop()
        out.append(node)
        for field in node._fields:
            value = getattr(node, field, None)
            if type(value) is list:
                todo += [v for v in value if isinstance(v, AST)]
            elif isinstance(value, AST):
                todo.append(value)
    return out


def names(nodes: Sequence[ast.AST], ctx: type) -> set[str]:
    """The names of the context ``ctx`` (``ast.Load``, ``ast.Store``) in ``nodes``."""
    return {n.id for n in walk(nodes) if type(n) is ast.Name and isinstance(n.ctx, ctx)}


def loads_and_stores(nodes: Sequence[ast.AST]) -> tuple[set[str], set[str]]:
    """The names read and the names assigned in ``nodes`` (one walk)."""
    loads: set[str] = set()
    stores: set[str] = set()
    for n in walk(nodes):
        if type(n) is ast.Name:
            (loads if isinstance(n.ctx, ast.Load) else stores).add(n.id)
    return loads, stores


def statements(source: str, line: int) -> list[ast.stmt]:
    """``source`` parsed, its statements at line ``line``."""
    return ast.parse("\n" * (line - 1) + source).body


def function_tree(func: Callable[..., Any]) -> tuple[ast.FunctionDef, str]:
    """A fresh syntax tree of ``func`` at its own line numbers, and its file name."""
    source, first, filename = _source(func)
    fdef = statements(source, first)[0]
    if not isinstance(fdef, ast.FunctionDef):
        raise InlineError(f"{func.__qualname__}: expected a function definition")
    return fdef, filename


@cache
def _source(func: Callable[..., Any]) -> tuple[str, int, str]:
    """The source of ``func``, its first line and file.

    Looked up once: a fresh tree is parsed from it for each use, cheaper than copying one.
    """
    lines, first = inspect.getsourcelines(func)
    return textwrap.dedent("".join(lines)), first, inspect.getsourcefile(func) or "<inlined>"


def without_docstring(body: list[ast.stmt]) -> list[ast.stmt]:
    """``body`` without a leading docstring."""
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
            and isinstance(body[0].value.value, str):
        return body[1:]
    return body


class _Helper:
    """One helper's tree, checked, with the helpers it calls written in.

    Its parameters, body, returned value, locals, and the globals its code reads (name -> object).
    """

    def __init__(self, func: Callable[..., Any], helpers: dict[Any, _Helper]):
        self.func = func
        where = f"inline helper {func.__module__}.{func.__qualname__}"
        fdef, _ = function_tree(func)
        a = fdef.args
        if a.vararg or a.kwarg or a.kwonlyargs or a.defaults or a.posonlyargs:
            raise InlineError(f"{where}: expected positional parameters only")
        self.params = [p.arg for p in a.args]
        body = without_docstring(fdef.body)
        if not body or not isinstance(body[-1], ast.Return) or body[-1].value is None:
            raise InlineError(f"{where}: expected the result returned by the last statement")
        for node in walk(body[:-1]):
            if isinstance(node, FORBIDDEN):
                raise InlineError(f"{where}, line {getattr(node, 'lineno', '?')}: "
                                  f"{type(node).__name__} is not allowed in a helper")
        own = func.__globals__
        local = names(body, ast.Store) | set(self.params)
        # a module's attribute (math.sin) is read once, when the code is generated: the
        # generated code calls it from its closure (a name of its own, _i0_math_sin)
        body = [cast(ast.stmt, _ModuleAttributes(own, local).visit(stmt)) for stmt in body]
        self.globals: dict[str, object] = {}
        for g in names(body, ast.Load) - local:
            if g.startswith(f"{PREFIX}0_"):
                self.globals[g] = _ModuleAttributes.value(own, g)
            elif not is_helper(own.get(g)):
                self.globals[g] = own[g] if g in own else getattr(builtins, g, _MISSING)
        # the helpers it calls, written in (their globals collected into these)
        inliner = _Inliner(set(), own, self.globals, helpers)
        self.body = inliner.expand(body[:-1], own, where)
        last = body[-1]
        assert isinstance(last, ast.Return) and last.value is not None
        self.value: ast.expr = last.value
        inliner.refuse_calls(self.value, own, where)
        self.stored = names(self.body, ast.Store)


class _ModuleAttributes(ast.NodeTransformer):
    """Replaces ``module.attr`` by the name ``_i0_module_attr``.

    ``module`` is a global module of ``namespace``, read.
    """

    def __init__(self, namespace: dict[str, Any], local: set[str]):
        self.namespace, self.local = namespace, local

    def visit_Attribute(self, node: ast.Attribute) -> ast.AST:
        value = node.value
        if isinstance(node.ctx, ast.Load) and isinstance(value, ast.Name) \
                and value.id not in self.local \
                and inspect.ismodule(self.namespace.get(value.id)) and "_" not in value.id:
            return ast.copy_location(ast.Name(f"{PREFIX}0_{value.id}_{node.attr}", ast.Load()),
                                     node)
        return self.generic_visit(node)

    @staticmethod
    def value(namespace: dict[str, Any], name: str) -> object:
        module, attr = name[len(PREFIX) + 2:].split("_", 1)
        return getattr(namespace[module], attr, _MISSING)


#: The helpers' checked trees, made once per process (a few thousand nodes in all).
_HELPERS: dict[Any, _Helper] = {}


class _Inliner:
    """Writes the helpers' bodies into a function's statements.

    The names it makes are ``_i{n}_{name}``, numbered in the order met (so the same tree gives the
    same names).

    ``caller_names``: the names of the function written into; ``namespace``: its globals;
    ``collect``: None to check the helpers' globals against ``namespace``, else a mapping that
    collects them (a helper's own inliner: they are checked where it is written in).
    """

    def __init__(self, caller_names: set[str], namespace: dict[str, Any],
                 collect: dict[str, object] | None = None,
                 helpers: dict[Any, _Helper] | None = None):
        self.count = 0                          # names made
        self.helpers: dict[Any, _Helper] = _HELPERS if helpers is None else helpers
        self.expanded = 0                       # calls written in
        self.caller_names = caller_names
        self.namespace = namespace
        self.collect = collect
        #: helpers' globals the function's module does not have (or has as other objects),
        #: by the names they get in the generated code (``_i0_{name}``): see compile_function
        self.bound: dict[str, object] = {}

    def fresh(self, name: str) -> str:
        self.count += 1
        return f"{PREFIX}{self.count}_{name}"

    def helper_of(self, call: ast.expr, namespace: dict[str, Any]) -> Any:
        if isinstance(call, ast.Call) and isinstance(call.func, ast.Name):
            obj = namespace.get(call.func.id)
            if is_helper(obj):
                return obj
        return None

    def refuse_calls(self, node: ast.AST, namespace: dict[str, Any], where: str) -> None:
        """Raise :class:`InlineError` for a helper called anywhere in ``node``."""
        for sub in walk([node]):
            if isinstance(sub, ast.Call) and self.helper_of(sub, namespace) is not None:
                raise InlineError(
                    f"{where}, line {sub.lineno}: the helper {ast.unparse(sub.func)} is called "
                    f"inside an expression; call it as the value of an assignment of its own")

    def expand(self, body: list[ast.stmt], namespace: dict[str, Any],
               where: str) -> list[ast.stmt]:
        """``body`` with every helper call written in (compound statements included)."""
        out: list[ast.stmt] = []
        for stmt in body:
            func = (self.helper_of(stmt.value, namespace)
                    if isinstance(stmt, ast.Assign) and len(stmt.targets) == 1 else None)
            if func is None:
                self.expand_blocks(stmt, namespace, where)
                out.append(stmt)
                continue
            assert isinstance(stmt, ast.Assign) and isinstance(stmt.value, ast.Call)
            self.refuse_calls(stmt.targets[0], namespace, where)
            for arg in stmt.value.args:
                self.refuse_calls(arg, namespace, where)
            helper = self.helpers.get(func)
            if helper is None:
                helper = self.helpers[func] = _Helper(func, self.helpers)
            out += self.written_in(stmt, helper, where)
        return out

    def expand_blocks(self, stmt: ast.stmt, namespace: dict[str, Any], where: str) -> None:
        """Expand the statement lists inside ``stmt``; refuse calls in its expressions."""
        for field in ("body", "orelse", "finalbody"):
            if isinstance(getattr(stmt, field, None), list):
                setattr(stmt, field, self.expand(getattr(stmt, field), namespace, where))
        for handler in getattr(stmt, "handlers", []):
            handler.body = self.expand(handler.body, namespace, where)
        for child in ast.iter_child_nodes(stmt):
            if not isinstance(child, (ast.stmt, ast.excepthandler)):
                self.refuse_calls(child, namespace, where)

    def written_in(self, stmt: ast.Assign, helper: _Helper, where: str) -> list[ast.stmt]:
        """The statements replacing ``stmt`` = ``targets = helper(args)``."""
        call = stmt.value
        assert isinstance(call, ast.Call)
        name = helper.func.__name__
        if call.keywords or any(isinstance(a, ast.Starred) for a in call.args) \
                or len(call.args) != len(helper.params):
            raise InlineError(f"{where}, line {stmt.lineno}: {name} takes "
                              f"{len(helper.params)} positional arguments")
        target = stmt.targets[0]
        targets = target.elts if isinstance(target, ast.Tuple) else [target]
        ids = [t.id for t in targets if isinstance(t, ast.Name)]
        named = [i for i in ids if i != "_"]
        if len(ids) != len(targets) or len(set(named)) != len(named):
            raise InlineError(f"{where}, line {stmt.lineno}: the result of {name} must be "
                              f"assigned to distinct names")
        globals_ = self.bind_globals(helper, where)
        self.expanded += 1
        rename = {v: self.fresh(v) for v in sorted(helper.stored)}
        rename.update(globals_)
        fresh = set(rename.values())
        prelude: list[ast.stmt] = []
        constants: dict[str, ast.Constant] = {}
        for param, arg in zip(helper.params, call.args):
            if param not in helper.stored and isinstance(arg, ast.Name):
                rename[param] = arg.id
            elif param not in helper.stored and isinstance(arg, ast.Constant):
                constants[param] = arg
            else:                          # evaluated once, first, into a name of its own
                if param not in rename:
                    rename[param] = self.fresh(param)
                    fresh.add(rename[param])
                prelude.append(ast.Assign(targets=[ast.Name(rename[param], ast.Store())],
                                          value=arg))
        body = prelude + [_clone(s, rename, constants) for s in helper.body]
        value = _clone(helper.value, rename, constants)
        out = body + self.result(ids, value, body, fresh)
        for node in walk(out):                                 # at the line of the call
            if isinstance(node, (ast.stmt, ast.expr)):
                ast.copy_location(node, stmt)
        return out

    def bind_globals(self, helper: _Helper, where: str) -> dict[str, str]:
        """The globals of ``helper`` where it is written in, and the renaming they need.

        A global that is the same object there keeps its name, any other is bound under a name of
        its own (returned as the renaming); a helper's own inliner collects them instead (checked
        where it lands).
        """
        name, rename = helper.func.__name__, {}
        for g, obj in sorted(helper.globals.items()):
            if obj is _MISSING:
                raise InlineError(f"{where}: {name} reads the global '{g}', which is not "
                                  f"defined")
            if self.collect is not None:
                if self.collect.setdefault(g, obj) is not obj:
                    raise InlineError(f"{where}: {name} reads the global '{g}', another object "
                                      f"than the helper calling it does")
                continue
            ns = self.namespace
            theirs = ns[g] if g in ns else getattr(builtins, g, _MISSING)
            if obj is theirs and g not in self.caller_names and not g.startswith(PREFIX):
                continue
            bound = next((b for b, o in self.bound.items() if o is obj), None)
            if bound is None:
                bound = g if g.startswith(f"{PREFIX}0_") else f"{PREFIX}0_{g}"
                if bound in self.bound:
                    bound += f"_{len(self.bound)}"
                self.bound[bound] = obj
            rename[g] = bound
        return rename

    @staticmethod
    def result(targets: list[str], value: ast.expr, body: list[ast.stmt],
               fresh: set[str]) -> list[ast.stmt]:
        """Bind the ``targets`` to the returned ``value``.

        A local of the helper returned by name takes its target's name in ``body`` (nothing copied),
        the rest is assigned at the end (at once: the values are read before any target is written).
        """
        values = value.elts if isinstance(value, ast.Tuple) and len(targets) > 1 else [value]
        if len(targets) > 1 and (len(values) != len(targets)
                                 or any(isinstance(v, ast.Starred) for v in values)):
            return [ast.Assign(targets=[_store_tuple(targets)], value=value)]
        stored = names(body, ast.Store)
        used = names(body, ast.Load) | stored | names([value], ast.Load)
        taken: dict[str, str] = {}
        rest: list[tuple[str, ast.expr]] = []
        for t, v in zip(targets, values):
            if t == "_" and (v.id in fresh if isinstance(v, ast.Name) else _pure(v)):
                continue                           # a result not used: nothing to bind
            if isinstance(v, ast.Name) and v.id in fresh and v.id in stored \
                    and v.id not in taken and t not in used:
                taken[v.id] = t
            else:
                rest.append((t, v))
        if taken:
            for sub in walk(body):
                if type(sub) is ast.Name and sub.id in taken:
                    sub.id = taken[sub.id]
        rest = [(t, _clone(v, taken, {})) for t, v in rest]
        if len(rest) == 1:
            return [ast.Assign(targets=[ast.Name(rest[0][0], ast.Store())], value=rest[0][1])]
        if rest:
            return [ast.Assign(targets=[_store_tuple([t for t, _ in rest])],
                               value=ast.Tuple([v for _, v in rest], ast.Load()))]
        return []


#: The nodes of an expression whose evaluation has no effect but its value (nothing called,
#: looked up or indexed).
_PURE = (ast.Name, ast.Constant, ast.BinOp, ast.UnaryOp, ast.BoolOp, ast.Compare, ast.IfExp,
         ast.operator, ast.unaryop, ast.boolop, ast.cmpop, ast.Load)


def _pure(node: ast.expr) -> bool:
    """Whether ``node`` is arithmetic and comparisons on names and numbers only."""
    return all(isinstance(n, _PURE) for n in walk([node]))


def _store_tuple(ids: list[str]) -> ast.Tuple:
    return ast.Tuple([ast.Name(i, ast.Store()) for i in ids], ast.Store())


_MISSING = object()


def _clone(node: Any, rename: dict[str, str] | None = None,
           constants: dict[str, ast.Constant] | None = None) -> Any:
    """A copy of the tree ``node`` (a node or a list of them), renamed and with constants.

    Its names are renamed by ``rename`` and the loads of the names in ``constants`` replaced by
    those constants (faster than ``copy.deepcopy``).
    """
    if isinstance(node, list):
        return [_clone(n, rename, constants) for n in node]
    if not isinstance(node, ast.AST):
        return node
    if isinstance(node, ast.Name):
        if constants and isinstance(node.ctx, ast.Load) and node.id in constants:
            new: ast.AST = ast.Constant(constants[node.id].value)
        else:
            new = ast.Name(rename.get(node.id, node.id) if rename else node.id, node.ctx)
    elif isinstance(node, (ast.expr_context, ast.operator, ast.unaryop, ast.cmpop,
                           ast.boolop)):
        return node                                  # stateless singletons
    else:
        new = node.__class__(**{f: _clone(getattr(node, f, None), rename, constants)
                                for f in node._fields})
    for attr in node._attributes:
        if hasattr(node, attr):
            setattr(new, attr, getattr(node, attr))
    return new


def clone(node: Any) -> Any:
    """A copy of the syntax tree ``node`` (a node or a list of nodes)."""
    return _clone(node)


def expand_function(fdef: ast.FunctionDef, namespace: dict[str, Any], where: str
                    ) -> tuple[int, dict[str, object]]:
    """Write the helpers ``fdef`` calls into its body, in place.

    Parameters
    ----------
    fdef : ast.FunctionDef
        The function's tree (changed in place).
    namespace : dict
        The globals it will run with (where the helpers are looked up).
    where : str
        Names the function in the :class:`InlineError` raised for a call or helper that cannot
        be inlined.

    Returns
    -------
    count : int
        How many calls were written in.
    bound : dict
        The helpers' globals the function must be compiled with (:func:`compile_function`),
        by the names they have in it.
    """
    caller = (names([fdef], ast.Store) | names([fdef], ast.Load)
              | {a.arg for a in walk([fdef.args]) if isinstance(a, ast.arg)})
    inliner = _Inliner(caller, namespace)
    fdef.body = inliner.expand(fdef.body, namespace, where)
    return inliner.expanded, inliner.bound


def compile_function(fdef: ast.FunctionDef, filename: str, namespace: dict[str, Any],
                     bound: dict[str, object]) -> Any:
    """The function ``fdef`` defines, compiled.

    Parameters
    ----------
    fdef : ast.FunctionDef
        Its tree, line numbers set.
    filename : str
        The file its tracebacks name.
    namespace : dict
        The module globals it runs with.
    bound : dict
        Names it reads from its closure and their values (:func:`expand_function`).

    Returns
    -------
    function
    """
    body: list[ast.stmt] = [fdef]
    if bound:
        factory = statements(f"def _bind({', '.join(bound)}): pass", fdef.lineno)[0]
        assert isinstance(factory, ast.FunctionDef)
        factory.body = [fdef, *statements(f"return {fdef.name}", fdef.lineno)]
        body = [factory]
    module = ast.fix_missing_locations(ast.Module(body=body, type_ignores=[]))
    local: dict[str, Any] = {}
    exec(compile(module, filename, "exec"), namespace, local)
    return local["_bind"](*bound.values()) if bound else local[fdef.name]


@cache
def inlined(func: F) -> F:
    """``func`` with the helpers it calls written in (module documentation).

    Parameters
    ----------
    func : function
        A function whose source is available.

    Returns
    -------
    function
        The same results without the calls, made once per ``func``; ``func`` itself when it
        calls no helper or its source is not available.

    Raises
    ------
    InlineError
        A call of a helper, or a helper, that cannot be inlined.
    """
    try:
        fdef, filename = function_tree(func)
    except (OSError, TypeError):
        return func
    fdef.decorator_list = []
    count, bound = expand_function(fdef, func.__globals__,
                                   f"inlined({func.__module__}.{func.__qualname__})")
    if not count:
        return func
    out = compile_function(fdef, filename, func.__globals__, bound)
    out.__defaults__, out.__kwdefaults__ = func.__defaults__, func.__kwdefaults__
    out.__doc__, out.__qualname__ = func.__doc__, func.__qualname__
    return out
