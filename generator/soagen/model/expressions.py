"""Scalar expressions in topology files: numbers, parameter names and arithmetic.

A topology value such as ``mass: m1`` or ``offset: [0, 0, -h/2]`` is parsed once into a
small, safe expression tree (Python's ``ast`` restricted to numbers, names, ``+ - * / **``,
unary ``+``/``-``, parentheses, the constant ``pi`` and the functions of :data:`FUNCTIONS`).
It is evaluated later by whichever back end needs it: SymPy or CasADi symbols for the
generated model, plain floats for the numeric reference and for validation.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, cast

FUNCTION_ARITY: dict[str, int] = {
    "sin": 1,
    "cos": 1,
    "tan": 1,
    "sqrt": 1,
    "atan2": 2,
    "if_positive": 3,
}
"""The functions an expression may call, with their number of arguments.

``if_positive(x, a, b)`` is a where x > 0, else b (e.g. a ratio that is undefined, ``nan``,
where its denominator vanishes)."""
FUNCTIONS: tuple[str, ...] = tuple(FUNCTION_ARITY)
CONSTANTS: dict[str, float] = {"pi": math.pi, "nan": math.nan}
MAX_LENGTH = 1000
"""Longest expression text accepted (characters)."""
MAX_DEPTH = 50
"""Deepest nesting of operations accepted in an expression."""

_BINARY = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}
_ALLOWED: tuple[type[ast.AST], ...] = (
    ast.Constant,
    ast.Name,
    ast.BinOp,
    ast.UnaryOp,
    ast.Call,
    ast.Load,
    *_BINARY,
    ast.USub,
    ast.UAdd,
)
_OPERATOR_NAMES = {
    "Mod": "%",
    "FloorDiv": "//",
    "MatMult": "@",
    "BitAnd": "&",
    "BitOr": "|",
    "BitXor": "^",
    "LShift": "<<",
    "RShift": ">>",
    "Invert": "~",
    "Not": "not",
    "Compare": "comparisons",
    "BoolOp": "and/or",
    "IfExp": "if/else",
    "Attribute": "attributes (a.b)",
    "Subscript": "indexing (a[i])",
    "Tuple": "tuples (a, b)",
    "List": "lists",
    "Lambda": "lambda",
    "Starred": "*arguments",
}


class ExpressionError(ValueError):
    """An expression string that is not a valid arithmetic expression."""


def show(text: str, limit: int = 40) -> str:
    """``repr(text)``, shortened to about ``limit`` characters for error messages."""
    if len(text) > limit:
        return repr(text[: limit - 3]) + "..."
    return repr(text)


@dataclass(frozen=True)
class Expr:
    """A parsed scalar expression; ``text`` is what the user wrote."""

    text: str
    tree: ast.expr = field(compare=False, repr=False)

    @property
    def names(self) -> frozenset[str]:
        """Parameter names the expression refers to (functions and constants excluded)."""
        found = {n.id for n in ast.walk(self.tree) if isinstance(n, ast.Name)}
        return frozenset(found - set(FUNCTIONS) - set(CONSTANTS))

    def evaluate(
        self,
        env: Mapping[str, Any],
        functions: Mapping[str, Callable[..., Any]],
        constant: Callable[[float], Any] = float,
    ) -> Any:
        """Value with names from ``env``, calls from ``functions``, numbers via ``constant``."""
        return _eval(self.tree, _Context(env, functions, constant))


Scalar = float | Expr
"""A topology number: a plain float, or an expression over parameters."""


def parse_expression(text: str) -> Expr:
    """Parse ``text`` into an :class:`Expr`, rejecting anything but safe arithmetic.

    Raises :class:`ExpressionError` (a one-line message) for anything else: syntax errors,
    operators other than ``+ - * / **``, unknown functions or wrong argument counts,
    non-numeric or non-finite constants, non-ASCII text, too long or too deep expressions.
    """
    stripped = text.strip()
    if not stripped:
        raise ExpressionError("an empty string is not a number or an expression")
    if len(stripped) > MAX_LENGTH:
        raise ExpressionError(f"expression {show(stripped)} is longer than {MAX_LENGTH} characters")
    if not stripped.isascii() or not stripped.isprintable():
        raise ExpressionError(
            f"expression {show(stripped)} contains non-ASCII or control characters"
        )
    try:
        tree = ast.parse(stripped, mode="eval").body
    except (SyntaxError, ValueError, MemoryError, RecursionError) as exc:
        raise ExpressionError(
            f"{show(stripped)} is not a number or an arithmetic expression"
        ) from exc
    _check_depth(tree, stripped)
    calls = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    for node in ast.walk(tree):
        _check_node(node, stripped, id(node) in calls)
    return Expr(stripped, tree)


def _check_depth(tree: ast.AST, text: str) -> None:
    stack = [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise ExpressionError(f"expression {show(text)} is nested more than {MAX_DEPTH} deep")
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))


def _check_node(node: ast.AST, text: str, is_callee: bool) -> None:
    if not isinstance(node, _ALLOWED):
        kind = type(node).__name__
        what = _OPERATOR_NAMES.get(kind, kind)
        raise ExpressionError(f"{show(text)}: {what} not allowed (only + - * / ** and calls)")
    if isinstance(node, ast.Constant):
        value = node.value
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ExpressionError(f"{show(text)}: only numbers may appear as constants")
        try:
            finite = math.isfinite(float(value))
        except OverflowError:
            finite = False
        if not finite:
            number = ast.get_source_segment(text, node) or str(value)
            raise ExpressionError(f"{show(text)}: the number {show(number, 24)} is too large")
    if isinstance(node, ast.Name) and node.id in FUNCTION_ARITY and not is_callee:
        raise ExpressionError(f"{show(text)}: {node.id} is a function; call it as {node.id}(x)")
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTION_ARITY:
            raise ExpressionError(
                f"{show(text)}: unknown function; use one of {', '.join(FUNCTIONS)}"
            )
        if node.keywords:
            raise ExpressionError(f"{show(text)}: keyword arguments are not allowed")
        arity = FUNCTION_ARITY[node.func.id]
        if len(node.args) != arity:
            plural = "s" if arity != 1 else ""
            raise ExpressionError(
                f"{show(text)}: {node.func.id} takes {arity} argument{plural}, got {len(node.args)}"
            )


@dataclass(frozen=True)
class _Context:
    env: Mapping[str, Any]
    functions: Mapping[str, Callable[..., Any]]
    constant: Callable[[float], Any]


def _eval(node: ast.expr, ctx: _Context) -> Any:
    if isinstance(node, ast.Constant):
        return ctx.constant(float(cast("int | float", node.value)))  # _check_node checked it
    if isinstance(node, ast.Name):
        if node.id == "pi":
            return ctx.functions.get("pi", lambda: ctx.constant(math.pi))()
        if node.id in CONSTANTS:
            return ctx.constant(CONSTANTS[node.id])
        return ctx.env[node.id]
    if isinstance(node, ast.BinOp):
        return _BINARY[type(node.op)](_eval(node.left, ctx), _eval(node.right, ctx))
    if isinstance(node, ast.UnaryOp):
        value = _eval(node.operand, ctx)
        return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, ast.Call):
        assert isinstance(node.func, ast.Name)
        return ctx.functions[node.func.id](*(_eval(a, ctx) for a in node.args))
    raise ExpressionError(f"cannot evaluate {ast.dump(node)}")  # unreachable after _check_node


MATH_FUNCTIONS: dict[str, Callable[..., float]] = {
    "sin": math.sin,
    "cos": math.cos,
    "tan": math.tan,
    "sqrt": math.sqrt,
    "atan2": math.atan2,
    "if_positive": lambda x, a, b: a if x > 0 else b,
}


def evaluate_float(value: Scalar, env: Mapping[str, float]) -> float:
    """Numeric value of a topology scalar with parameters taken from ``env``.

    Raises ``ArithmeticError`` (division by zero, overflow) or ``ValueError`` (a math
    domain error, or a complex result such as ``(-1)**0.5``) when there is no real value.
    """
    if not isinstance(value, Expr):
        return float(value)
    try:
        result = value.evaluate(env, MATH_FUNCTIONS)
    except TypeError as exc:  # a complex intermediate passed on to a real function
        raise ValueError("the result is not a real number") from exc
    if isinstance(result, complex):
        raise ValueError("the result is not a real number (negative number to a fractional power)")
    return float(result)


@dataclass(frozen=True)
class _Dual:
    """A value and its gradient with respect to a few coordinates (forward mode)."""

    v: Any
    g: tuple[Any, ...]

    def _lift(self, other: Any) -> _Dual:
        return other if isinstance(other, _Dual) else _Dual(other, (0,) * len(self.g))

    def __add__(self, other: Any) -> _Dual:
        o = self._lift(other)
        return _Dual(self.v + o.v, tuple(a + b for a, b in zip(self.g, o.g, strict=True)))

    def __sub__(self, other: Any) -> _Dual:
        return self + (-self._lift(other))

    def __neg__(self) -> _Dual:
        return _Dual(-self.v, tuple(-a for a in self.g))

    def __mul__(self, other: Any) -> _Dual:
        o = self._lift(other)
        return _Dual(
            self.v * o.v, tuple(a * o.v + self.v * b for a, b in zip(self.g, o.g, strict=True))
        )

    def __truediv__(self, other: Any) -> _Dual:
        o = self._lift(other)
        return _Dual(
            self.v / o.v,
            tuple((a * o.v - self.v * b) / (o.v * o.v) for a, b in zip(self.g, o.g, strict=True)),
        )

    def __pow__(self, other: Any) -> _Dual:
        o = self._lift(other)
        if any(not _is_zero(b) for b in o.g):
            raise ExpressionError("an exponent may not depend on the coordinates x, y")
        return _Dual(self.v**o.v, tuple(o.v * self.v ** (o.v - 1) * a for a in self.g))


def _is_zero(x: Any) -> bool:
    try:
        return bool(x == 0)
    except (TypeError, ValueError):  # a symbolic value that is not a plain zero
        return False


def _dual_functions(f: Mapping[str, Callable[..., Any]]) -> dict[str, Callable[..., _Dual]]:
    """The functions of :data:`FUNCTIONS` on duals, with their derivatives."""

    def chain(value: Any, slope: Any, x: _Dual) -> _Dual:
        return _Dual(value, tuple(slope * a for a in x.g))

    def atan2(y: _Dual, x: _Dual) -> _Dual:
        r2 = x.v * x.v + y.v * y.v
        grad = tuple((x.v * b - y.v * a) / r2 for a, b in zip(x.g, y.g, strict=True))
        return _Dual(f["atan2"](y.v, x.v), grad)

    def if_positive(x: _Dual, a: Any, b: Any) -> _Dual:
        a, b = x._lift(a), x._lift(b)
        grad = tuple(f["if_positive"](x.v, ga, gb) for ga, gb in zip(a.g, b.g, strict=True))
        return _Dual(f["if_positive"](x.v, a.v, b.v), grad)

    return {
        "sin": lambda x: chain(f["sin"](x.v), f["cos"](x.v), x),
        "cos": lambda x: chain(f["cos"](x.v), -f["sin"](x.v), x),
        "tan": lambda x: chain(f["tan"](x.v), 1 + f["tan"](x.v) ** 2, x),
        "sqrt": lambda x: chain(f["sqrt"](x.v), 1 / (2 * f["sqrt"](x.v)), x),
        "atan2": atan2,
        "if_positive": if_positive,
    }


def value_and_gradient(
    expr: Scalar,
    env: Mapping[str, Any],
    coordinates: Mapping[str, Any],
    functions: Mapping[str, Callable[..., Any]],
    constant: Callable[[float], Any] = float,
) -> tuple[Any, tuple[Any, ...]]:
    """``expr`` and its partial derivatives by ``coordinates`` (in their order), exactly.

    Forward-mode differentiation of the expression tree in any back end: parameters in
    ``env`` are constants, ``coordinates`` (e.g. a terrain's x, y) the variables.
    """
    n = len(coordinates)
    if not isinstance(expr, Expr):
        return constant(float(expr)), tuple(constant(0.0) for _ in range(n))
    zero = (0,) * n
    duals: dict[str, Any] = {k: _Dual(v, zero) for k, v in env.items()}
    for i, (name, value) in enumerate(coordinates.items()):
        duals[name] = _Dual(value, tuple(1 if j == i else 0 for j in range(n)))
    lifted = _dual_functions(functions)
    lifted["pi"] = lambda: _Dual(functions.get("pi", lambda: constant(math.pi))(), zero)
    out = expr.evaluate(duals, lifted, lambda c: _Dual(constant(c), zero))
    return out.v, tuple(constant(0.0) + a for a in out.g)
