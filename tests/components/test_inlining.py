"""Helpers written into their callers (``components.inlining``): the inlined function gives the
results of the plain one, for every way of binding arguments and results, and what cannot be
inlined is refused."""
from __future__ import annotations

import ast
import math

import pytest

from components.inlining import (
    InlineError,
    compile_function,
    expand_function,
    function_tree,
    inline,
    inlined,
)


@inline
def sat(s):
    """s limited to [-1, 1]."""
    return -1.0 if s < -1.0 else 1.0 if s > 1.0 else s


@inline
def term(ed, i, di, nabla, eps, inv_phi):
    s = ed + i
    q = sat(s * inv_phi)                 # a helper calling a helper
    return di + nabla * s + eps * q, s


@inline
def swap(a, b):
    return b, a


@inline
def trig(phi):
    sf, cf = math.sin(phi), math.cos(phi)
    return sf, cf, sf * cf


@inline
def twice(a):
    b = a + 1.0
    return b, b                          # one local returned twice


@inline
def reassigns(a):
    a = 2.0 * a                          # a parameter assigned: the argument is copied
    return a


def caller(ed, i, di, a, b):
    v, s = term(ed, i, di, 1.5, 0.05, 20.0)       # constants and names as arguments
    a, b = swap(a, b)                             # results onto the arguments' names
    x, y, z = trig(v + a)                         # an expression as argument
    q = sat(x)
    if q > 0:                                     # inside a block
        w = sat(q + 3.0)
    else:
        w, _ = twice(q)
    c = reassigns(a)
    d, e = twice(c)
    return v, s, a, b, x, y, z, q, w, c, d, e


@pytest.mark.parametrize("args", [(0.1, 0.2, 0.3, 1.0, 2.0), (-3.0, 0.2, 0.3, -1.0, 2.0),
                                  (0.001, 0.0, -0.3, 5.0, -2.0), (1e-9, -0.5, 4.0, 0.0, 0.0)])
def test_the_inlined_function_gives_the_plain_results(args):
    fast = inlined(caller)
    assert fast is not caller and inlined(caller) is fast        # made once
    assert fast(*args) == caller(*args)


def test_no_call_is_left_and_results_are_not_copied():
    fdef, _ = function_tree(caller)
    count, bound = expand_function(fdef, globals(), "test")
    assert count == 8                                  # the calls in caller
    assert bound == {"_i0_math_sin": math.sin, "_i0_math_cos": math.cos}   # read once
    calls = {n.func.id for n in ast.walk(fdef) if isinstance(n, ast.Call)
             and isinstance(n.func, ast.Name)}
    assert calls == set(bound)                   # only math.sin and math.cos are called
    code = ast.unparse(fdef)
    assert "s = ed + i" in code                  # term's local s is the caller's s
    swap = ast.dump(ast.parse("a, b = (b, a)").body[0])    # as a tree: unparse differs by version
    assert any(ast.dump(st) == swap for st in fdef.body)


def test_a_function_without_helpers_is_itself():
    def plain(x):
        return 2.0 * x
    assert inlined(plain) is plain


def in_expression(x):
    return 1.0 + sat(x)


def with_keywords(x):
    y = sat(s=x)
    return y


def onto_an_attribute(x, o):
    o.y = sat(x)
    return o


@pytest.mark.parametrize("func, match", [
    (in_expression, "inside an expression"),
    (with_keywords, "positional arguments"),
    (onto_an_attribute, "distinct names"),
])
def test_calls_that_cannot_be_inlined_are_refused(func, match):
    with pytest.raises(InlineError, match=match):
        inlined(func)


@inline
def early_return(x):
    if x > 0.0:
        return x
    return -x


@inline
def with_comprehension(x):
    y = sum([v for v in x])
    return y


def calls_early_return(x):
    y = early_return(x)
    return y


def calls_comprehension(x):
    y = with_comprehension(x)
    return y


def test_helpers_that_cannot_be_inlined_are_refused():
    with pytest.raises(InlineError, match="Return is not allowed"):
        inlined(calls_early_return)
    with pytest.raises(InlineError, match="ListComp is not allowed"):
        inlined(calls_comprehension)


def test_a_helpers_global_is_its_own_where_the_caller_has_another():
    """The caller's module has no (or another) ``math``: the written-in trig still reads its
    own module's ``math`` (through the generated function's closure)."""
    namespace = {"trig": trig, "math": None, "__builtins__": __builtins__}
    source = "def f(v):\n    x, y, z = trig(v)\n    return x, y, z\n"
    tree = ast.parse(source).body[0]
    assert isinstance(tree, ast.FunctionDef)
    count, bound = expand_function(tree, namespace, "test")
    assert count == 1 and bound == {"_i0_math_sin": math.sin, "_i0_math_cos": math.cos}
    f = compile_function(tree, "<test>", namespace, bound)
    assert f(0.3) == trig(0.3)
