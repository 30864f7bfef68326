"""Scalar expressions in topology files: numbers, parameter names and arithmetic.

A topology value such as ``mass: m1`` or ``offset: [0, 0, -h/2]`` is parsed once into a
small, safe expression tree (Python's ``ast`` restricted to numbers, names, ``+ - * / **``,
unary minus and a few functions). It is evaluated later by whichever back end needs it:
SymPy or CasADi symbols for the generated model, plain floats for the numeric reference.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

FUNCTIONS: tuple[str, ...] = ("sin", "cos", "tan", "sqrt", "atan2")
CONSTANTS: dict[str, float] = {"pi": math.pi}

_BINARY = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}


class ExpressionError(ValueError):
    """An expression string that is not a valid arithmetic expression."""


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
    """Parse ``text`` into an :class:`Expr`, rejecting anything but safe arithmetic."""
    try:
        tree = ast.parse(text.strip(), mode="eval").body
    except SyntaxError as exc:
        raise ExpressionError(f"{text!r} is not an arithmetic expression") from exc
    for node in ast.walk(tree):
        _check_node(node, text)
    return Expr(text.strip(), tree)


def _check_node(node: ast.AST, text: str) -> None:
    allowed = (ast.Constant, ast.Name, ast.BinOp, ast.UnaryOp, ast.Call, ast.Load)
    allowed += tuple(_BINARY) + (ast.USub, ast.UAdd)
    if not isinstance(node, allowed):
        raise ExpressionError(f"{text!r}: '{type(node).__name__}' is not allowed")
    if isinstance(node, ast.Constant) and (
        isinstance(node.value, bool) or not isinstance(node.value, int | float)
    ):
        raise ExpressionError(f"{text!r}: only numbers may appear as constants")
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            raise ExpressionError(
                f"{text!r}: unknown function; use one of {', '.join(FUNCTIONS)}"
            )
        if node.keywords:
            raise ExpressionError(f"{text!r}: keyword arguments are not allowed")


@dataclass(frozen=True)
class _Context:
    env: Mapping[str, Any]
    functions: Mapping[str, Callable[..., Any]]
    constant: Callable[[float], Any]


def _eval(node: ast.expr, ctx: _Context) -> Any:
    if isinstance(node, ast.Constant):
        return ctx.constant(float(node.value))
    if isinstance(node, ast.Name):
        if node.id == "pi":
            return ctx.functions.get("pi", lambda: ctx.constant(math.pi))()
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
}


def evaluate_float(value: Scalar, env: Mapping[str, float]) -> float:
    """Numeric value of a topology scalar with parameters taken from ``env``."""
    if isinstance(value, Expr):
        return float(value.evaluate(env, MATH_FUNCTIONS))
    return float(value)
