"""The small algebra the operator code is written over, with a CasADi SX and a SymPy back end.

Matrices of both back ends already support ``@``, ``+``, ``-``, ``.T``, slicing and
``A[i, j]``; this interface adds what differs: construction, concatenation, elementary
functions, solving small systems and turning topology scalars into back-end scalars.
The dynamics stages (spatial, joints, tree) never import casadi or sympy directly.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import casadi as ca
import sympy as sp

from soagen.model.expressions import Expr, Scalar

Mat = Any
"""A back-end matrix: ``casadi.SX`` or ``sympy.Matrix``; vectors are n x 1."""
Sym = Any
"""A back-end scalar: a 1x1 ``casadi.SX`` or a ``sympy.Expr``."""


class Algebra(Protocol):
    """What the operator code needs from a symbolic back end."""

    name: str

    def symbols(self, name: str, labels: Sequence[str]) -> Mat:
        """A column vector of fresh symbols, one per label."""
        ...

    def zeros(self, rows: int, cols: int) -> Mat: ...

    def eye(self, n: int) -> Mat: ...

    def matrix(self, rows: Sequence[Sequence[Sym | float]]) -> Mat:
        """A matrix from nested rows of scalars."""
        ...

    def vertcat(self, blocks: Sequence[Mat]) -> Mat: ...

    def horzcat(self, blocks: Sequence[Mat]) -> Mat: ...

    def constant(self, value: float) -> Sym:
        """A numeric constant (exact rational in SymPy)."""
        ...

    def functions(self) -> Mapping[str, Callable[..., Sym]]:
        """sin, cos, tan, sqrt, atan2 for this back end (used by topology expressions)."""
        ...

    def solve(self, A: Mat, b: Mat) -> Mat:
        """X with A x = b for a small square A (a joint's D_k: 1x1 or 3x3)."""
        ...

    def if_positive(self, x: Sym, a: Sym, b: Sym) -> Sym:
        """``a`` where x > 0, else ``b`` (a contact that acts only while pressed)."""
        ...

    def solve_regular(self, A: Mat, b: Mat) -> Mat:
        """A^-1 b for a square A that is regular wherever it is used (E_dep of (17))."""
        ...

    def simplify(self, x: Mat) -> Mat:
        """Algebraic simplification where the back end offers it; identity for SX."""
        ...


def scalar(alg: Algebra, value: Scalar, env: Mapping[str, Sym]) -> Sym:
    """A topology scalar (float or parameter expression) as a back-end scalar."""
    if isinstance(value, Expr):
        return value.evaluate(env, alg.functions(), alg.constant)
    return alg.constant(value)


def pick(
    alg: Algebra, X: Mat, rows: Sequence[int] | None = None, cols: Sequence[int] | None = None
) -> Mat:
    """The sub-matrix of X at ``rows`` and ``cols`` (all when None), in the given order."""
    if rows is not None:
        X = alg.vertcat([X[r, :] for r in rows]) if rows else alg.zeros(0, X.shape[1])
    if cols is not None:
        X = alg.horzcat([X[:, c] for c in cols]) if cols else alg.zeros(X.shape[0], 0)
    return X


def column(alg: Algebra, values: Sequence[Scalar], env: Mapping[str, Sym]) -> Mat:
    """A column vector from topology scalars."""
    return alg.matrix([[scalar(alg, v, env)] for v in values])


class CasadiSX:
    """CasADi SX back end: scales to any size; common subexpressions are shared in C."""

    name = "casadi"

    def symbols(self, name: str, labels: Sequence[str]) -> Mat:
        return ca.SX.sym(name, len(labels))

    def zeros(self, rows: int, cols: int) -> Mat:
        return ca.SX.zeros(rows, cols)

    def eye(self, n: int) -> Mat:
        return ca.SX.eye(n)

    def matrix(self, rows: Sequence[Sequence[Sym | float]]) -> Mat:
        return ca.vertcat(*[ca.horzcat(*[ca.SX(v) for v in row]) for row in rows])

    def vertcat(self, blocks: Sequence[Mat]) -> Mat:
        return ca.vertcat(*blocks)

    def horzcat(self, blocks: Sequence[Mat]) -> Mat:
        return ca.horzcat(*blocks)

    def constant(self, value: float) -> Sym:
        return ca.SX(float(value))

    def functions(self) -> Mapping[str, Callable[..., Sym]]:
        return {
            "sin": ca.sin,
            "cos": ca.cos,
            "tan": ca.tan,
            "sqrt": ca.sqrt,
            "atan2": ca.atan2,
            "if_positive": lambda x, a, b: ca.if_else(x > 0, a, b),
        }

    def solve(self, A: Mat, b: Mat) -> Mat:
        if A.shape == (1, 1):
            return b / A[0, 0]
        return _gaussian_elimination(self, A, b)

    def if_positive(self, x: Sym, a: Sym, b: Sym) -> Sym:
        return ca.if_else(x > 0, a, b)

    def solve_regular(self, A: Mat, b: Mat) -> Mat:
        """A^-1 b by symbolic QR (valid wherever A is regular), refined once.

        CasADi's symbolic QR alone loses ~cond(A)^2 eps (1.3e-9 of 40 seen for a 12 x 12
        E_dep of cond 231); one step of iterative refinement, which reuses the same
        factorisation through common subexpressions, brings it to ~1e-13.
        """
        x = ca.solve(A, b)
        return x + ca.solve(A, b - A @ x)

    def simplify(self, x: Mat) -> Mat:
        return x


class SymPy:
    """SymPy back end: exact, simplifiable, printable; for small systems."""

    name = "sympy"

    def symbols(self, name: str, labels: Sequence[str]) -> Mat:
        return sp.Matrix([sp.Symbol(label, real=True) for label in labels])

    def zeros(self, rows: int, cols: int) -> Mat:
        return sp.zeros(rows, cols)

    def eye(self, n: int) -> Mat:
        return sp.eye(n)

    def matrix(self, rows: Sequence[Sequence[Sym | float]]) -> Mat:
        return sp.Matrix([[sp.sympify(v) for v in row] for row in rows])

    def vertcat(self, blocks: Sequence[Mat]) -> Mat:
        return sp.Matrix.vstack(*blocks)

    def horzcat(self, blocks: Sequence[Mat]) -> Mat:
        return sp.Matrix.hstack(*blocks)

    def constant(self, value: float) -> Sym:
        exact = sp.Rational(repr(float(value)))  # 0.3 -> 3/10: exact, readable
        return exact if exact.q <= 10**6 else sp.Float(value)

    def functions(self) -> Mapping[str, Callable[..., Sym]]:
        return {
            "sin": _numeric_if_constant(sp.sin),
            "cos": _numeric_if_constant(sp.cos),
            "tan": _numeric_if_constant(sp.tan),
            "sqrt": _numeric_if_constant(sp.sqrt),
            "atan2": _numeric_if_constant(sp.atan2),
            "if_positive": lambda x, a, b: sp.Piecewise((a, x > 0), (b, True)),
            "pi": lambda: sp.pi,
        }

    def solve(self, A: Mat, b: Mat) -> Mat:
        if A.shape == (1, 1):
            return b / A[0, 0]
        return A.LUsolve(b)

    def if_positive(self, x: Sym, a: Sym, b: Sym) -> Sym:
        return sp.Piecewise((a, x > 0), (b, True))

    def solve_regular(self, A: Mat, b: Mat) -> Mat:
        return A.LUsolve(b)

    def simplify(self, x: Mat) -> Mat:
        return x.applyfunc(lambda e: sp.trigsimp(sp.simplify(e)))


def _numeric_if_constant(f: Callable[..., Sym]) -> Callable[..., Sym]:
    """``f`` that returns a Float for constant arguments it cannot evaluate exactly.

    cos(2.45) of a fixed rotation stays ``cos(49/20)`` in SymPy and every product with it
    grows; as a Float it folds into the other constants.
    """

    def g(*args: Sym) -> Sym:
        y = f(*args)
        if getattr(y, "is_number", False) and y.has(sp.sin, sp.cos, sp.tan, sp.atan2, sp.Pow):
            return sp.Float(y.evalf(17), 17)
        return y

    return g


def _gaussian_elimination(alg: Algebra, A: Mat, b: Mat) -> Mat:
    """Symbolic solve of a small dense system by Gaussian elimination without pivoting.

    Only for symmetric positive definite A (articulated inertias D_k, Lambda = G M^-1 G^T,
    diagonal blocks of M), whose pivots are positive wherever A is.
    """
    n = A.shape[0]
    A = [[A[i, j] for j in range(n)] for i in range(n)]
    x = [[b[i, j] for j in range(b.shape[1])] for i in range(n)]
    for k in range(n):
        for i in range(k + 1, n):
            f = A[i][k] / A[k][k]
            A[i] = [A[i][j] - f * A[k][j] for j in range(n)]
            x[i] = [x[i][j] - f * x[k][j] for j in range(len(x[i]))]
    for k in reversed(range(n)):
        for i in range(k):
            f = A[i][k] / A[k][k]
            x[i] = [x[i][j] - f * x[k][j] for j in range(len(x[i]))]
        x[k] = [v / A[k][k] for v in x[k]]
    return alg.matrix(x)
