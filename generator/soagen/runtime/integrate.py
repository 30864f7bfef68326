"""Integration of a generated model's ode with the closure held: adaptive Dormand-Prince 5(4).

Steps with error control, rows from the continuous extension at the output times, closed
chains projected back onto the closure after every step and at every row, and clean stops
(NaN or inf, a step under the floor, step and wall-clock limits, Ctrl-C) that keep what was
computed. Times in s, states x = [q; qd] in the model's order (model.json names.x).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from soagen.numerics import RANK_RCOND, gauss_newton
from soagen.runtime.model import GeneratedModel

# Dormand-Prince 5(4) tableau (Hairer, Norsett, Wanner, Solving ODEs I, table 5.2).
_DP_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)


_DP_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
    (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
)


_DP_E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)


# Dense output of Dormand-Prince 5(4): the 4th-order continuous extension (Hairer, Norsett,
# Wanner, Solving ODEs I, II.6, eq. (6.12); the coefficients of scipy's RK45). With the
# stages K of a step from t to t + h, x(t + theta h) = x + h * (K^T P) [theta, ..., theta^4].
_DP_P = np.array(
    [
        [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
        [0, 0, 0, 0],
        [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
        [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
        [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
        [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
        [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
    ]
)


@dataclass
class Trajectory:
    """A simulation: accepted steps (t, x) and the states at the requested output times.

    ``t`` (s) and ``x`` (rows x = [q; qd]) are the accepted steps (projected onto the
    closure). ``t_out`` / ``x_out`` are the output times reached and the states there,
    from the Dormand-Prince continuous extension (projected onto the closure too); the
    last output time is the end of the run. ``incomplete`` is None for a run that reached
    its end (or its stop condition), else the one-line reason it stopped early;
    ``interrupted`` is true when that reason is Ctrl-C (KeyboardInterrupt).
    """

    t: np.ndarray
    x: np.ndarray
    largest_correction: float
    """Largest Newton correction of q in one projection (rad, m): the drift per step."""
    t_out: np.ndarray = field(default_factory=lambda: np.zeros(0))
    x_out: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    incomplete: str | None = None
    interrupted: bool = False
    stopped: bool = False
    """True when the ``stop`` condition ended the run (a complete result)."""
    steps: int = 0
    rejected: int = 0


def _dopri_step(
    f: Callable[[float, np.ndarray], np.ndarray], t: float, x: np.ndarray, h: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One Dormand-Prince step: (x at t + h, error estimate, stages K as rows)."""
    K = np.zeros((7, x.size))
    for i, (c, a) in enumerate(zip(_DP_C, _DP_A, strict=True)):
        K[i] = f(t + c * h, x + h * (np.asarray(a) @ K[: len(a)]) if a else x)
    x_new = x + h * (np.asarray(_DP_A[6]) @ K[:6])
    err = h * (np.asarray(_DP_E) @ K)
    return x_new, err, K


def dense_state(x: np.ndarray, K: np.ndarray, h: float, theta: float) -> np.ndarray:
    """State at t + theta h (0 <= theta <= 1) of the step from (t, x) with stages K."""
    return x + h * ((K.T @ _DP_P) @ np.cumprod(np.full(4, theta)))


def _values(result: Any) -> np.ndarray:
    """A CasADi call's numbers; an evaluation that SIGINT cut short is KeyboardInterrupt.

    CasADi returns None, or a DM whose ``full()`` is None, when a signal interrupts it.
    """
    values = result.full() if result is not None else None
    if values is None:
        raise KeyboardInterrupt
    return np.asarray(values)


class ClosureProjection:
    """Holds a closed chain on its constraint manifold between integration steps.

    q: Gauss-Newton on the generated closure residual (minimum-norm steps over all
    joints); qd: orthogonal projection onto the null space of the generated G. Uses no
    partition of q, so it cannot meet a singular E_dep.
    """

    def __init__(self, closure: ca.Function, p: list[float]) -> None:
        self.n_q = closure.size1_in(0)  # joints and rolling contacts: x = [q; qd]
        q = ca.MX.sym("q", self.n_q)
        r, G = closure(q, p)
        self.residual_and_jacobian = ca.Function("rj", [q], [r, ca.jacobian(r, q)])
        self.G = ca.Function("G", [q], [G])

    def _rj(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, dr = self.residual_and_jacobian(q)
        return _values(r).ravel(), _values(dr)

    def __call__(self, x: np.ndarray, tol: float = 1e-12) -> tuple[np.ndarray, float]:
        n = self.n_q
        q, moved, _ = gauss_newton(self._rj, x[:n], tol, 20)
        G, qd = _values(self.G(q)), x[n:].copy()
        qd -= np.linalg.lstsq(G, G @ qd, rcond=RANK_RCOND)[0]
        return np.concatenate([q, qd]), moved


@dataclass(frozen=True)
class OutputGrid:
    """Output times 0, step, 2 step, ... (s) and ``end`` always the last, made one by one.

    (A long run at a fine step needs no array of every time: 1e6 s at 0.01 s would be
    800 MB.) ``grid[k]`` is the k-th time, ``grid.size`` how many there are.
    """

    step: float
    end: float

    @property
    def _n(self) -> int:
        return math.floor(self.end / self.step * (1 + 1e-12))

    @property
    def size(self) -> int:
        return self._n + 1 if self.end - self._n * self.step <= 1e-9 * self.step else self._n + 2

    def __getitem__(self, k: int) -> float:
        return self.end if k == self.size - 1 else k * self.step

    def array(self) -> np.ndarray:
        """Every time, as an array (for short runs)."""
        return np.array([self[k] for k in range(self.size)])


class _Listed:
    """Output times given as an array, with the interface of :class:`OutputGrid`."""

    def __init__(self, times: Any) -> None:
        self.times = np.asarray([] if times is None else times, dtype=float)
        self.size = self.times.size

    def __getitem__(self, k: int) -> float:
        return float(self.times[k])


class IntegrationStop(Exception):
    """Raised by an input or stop callback to end a run cleanly; ``str()`` is the reason."""


@dataclass(frozen=True)
class Limits:
    """When :func:`simulate` gives up (each ends the run with what was computed so far).

    ``max_steps``: accepted plus rejected steps (None: max(10^6, 1000 t_end / h_max)).
    ``wall_seconds``: wall-clock time (s; None: no limit). ``max_state``: largest
    magnitude of a state entry (rad, m, rad/s, m/s) before the run counts as diverged.
    ``min_step_factor``: a step below this times max(|t|, t_end) (s) is too small.
    """

    max_steps: int | None = None
    wall_seconds: float | None = None
    max_state: float = 1e12
    min_step_factor: float = 1e-13


def _listed(names: list[str], mask: np.ndarray, most: int = 4) -> str:
    """The names where ``mask`` holds: ``a, b, c (+2 more)``."""
    chosen = [n for n, m in zip(names, mask, strict=True) if m]
    extra = f" (+{len(chosen) - most} more)" if len(chosen) > most else ""
    return ", ".join(chosen[:most]) + extra


def likely_cause(model: GeneratedModel, x: np.ndarray, u: np.ndarray, p: list[float]) -> str:
    """Why the model's derivative is not finite at state x with inputs u (one phrase)."""
    names = model.info["names"]
    n = len(names["q"])
    if not np.all(np.isfinite(x)):
        return f"the state is not finite in {_listed(names['x'], ~np.isfinite(x))}"
    if not np.all(np.isfinite(u)):
        return f"the inputs {_listed(names['tau'], ~np.isfinite(u))} are not finite"
    if not np.all(np.isfinite(p)):
        return f"the parameters {_listed(names['p'], ~np.isfinite(np.asarray(p, float)))} are NaN"
    if "mass_matrix" in model.functions:
        M = model.functions["mass_matrix"](x[:n], p).full()
        if not np.all(np.isfinite(M)):
            return "the mass matrix is not finite here (check the parameters)"
        eig = np.linalg.eigvalsh((M + M.T) / 2)
        if eig[0] <= 1e-12 * max(abs(eig[-1]), 1e-300):
            return (
                f"the mass matrix is singular here (eigenvalues {eig[0]:.3g} .. {eig[-1]:.3g}): "
                "a zero or negative mass, inertia or length among the parameters"
            )
    return (
        "the forces are undefined here: most likely a spring or damper whose two ends "
        "coincide (a zero length has no direction; move one end or start elsewhere), or a "
        "force or output expression that is undefined at this state"
    )


def simulate(
    model: GeneratedModel,
    x0: np.ndarray,
    t_end: float,
    u: Callable[[float, np.ndarray], np.ndarray] | None = None,
    p: list[float] | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-9,
    h_max: float = 0.01,
    stop: Callable[[float, np.ndarray], bool] | None = None,
    t_out: np.ndarray | OutputGrid | None = None,
    limits: Limits = Limits(),
    progress: Callable[[float, int, float], None] | None = None,
) -> Trajectory:
    """Integrate the model's ``ode`` from x0 = [q; qd] to t_end (s), adaptive DOPRI5(4).

    ``u(t, x)`` gives the inputs tau at time t and state x (default zero): open-loop
    histories or state feedback. Closed chains are projected back onto the closure after
    every accepted step (:class:`ClosureProjection`). ``stop(t, x)`` true after an
    accepted step ends the run there (e.g. a vehicle that has rolled over).

    ``t_out`` (s, increasing, in [0, t_end]; an array or an :class:`OutputGrid`, which
    makes them one by one; default: none) are the output times: their
    states come from the continuous extension of the step that contains them (4th order,
    the local error of the step's size), projected onto the closure like the steps; the
    end of the run (t_end, or the stop) is always the last output.

    The run never raises for what happens while integrating: a NaN or inf in the state or
    derivative, a step under the floor, the step or wall-clock limits (:class:`Limits`),
    an :class:`IntegrationStop`, ArithmeticError or ValueError from ``u`` or ``stop``,
    and Ctrl-C (KeyboardInterrupt) end it with what was computed and the reason in
    ``Trajectory.incomplete``. ``progress(t, steps, wall_seconds)`` (if given) is
    called about once a second. Bad arguments (a non-finite or non-positive t_end, rtol,
    atol or h_max) raise ValueError.
    """
    import time

    for label, value in (("t_end", t_end), ("rtol", rtol), ("atol", atol), ("h_max", h_max)):
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ValueError(f"{label} must be a finite number > 0 (got {value!r})")
    p = model.parameter_defaults if p is None else list(p)
    n_u = model.info["sizes"]["tau"]
    u = u or (lambda _t, _x: np.zeros(n_u))
    ode = model.functions["ode"]
    x_names = list(model.info["names"]["x"])
    project = (
        ClosureProjection(model.functions["closure"], p) if "closure" in model.functions else None
    )
    max_steps = limits.max_steps or int(max(1e6, min(1e12, 1000 * t_end / h_max)))
    outputs = t_out if isinstance(t_out, OutputGrid) else _Listed(t_out)

    class _Bad(Exception):
        """A stage whose derivative is not finite (reject the step)."""

    def f(t: float, x: np.ndarray) -> np.ndarray:
        ut = np.asarray(u(t, x), dtype=float)
        xdot = _values(ode(x, ut, p)).ravel()
        if not np.all(np.isfinite(xdot)):
            raise _Bad(t, x, ut, xdot)
        return xdot

    t, x, h = 0.0, np.asarray(x0, float).copy(), min(h_max, 1e-3, t_end)
    largest, steps, rejected, reason, interrupted, stopped = 0.0, 0, 0, None, False, False
    ts, xs = [t], [x.copy()]
    t_done: list[float] = []
    x_done: list[np.ndarray] = []
    k_out = 0
    wall0 = last_report = time.perf_counter()
    recent_h: list[float] = []
    last_bad: tuple[Any, ...] | None = None

    def at(t_: float) -> str:
        return f"t = {t_:.9g} s"

    sigint = _SigintFlag()
    try:
        if not np.all(np.isfinite(x)):
            raise IntegrationStop(
                f"{at(t)}: the initial state is not finite in "
                f"{_listed(x_names, ~np.isfinite(x))} (give finite initial values)"
            )
        if project is not None:  # start on the constraint manifold; traj.x[0] is that state
            x, _ = project(x)
            ts[0], xs[0] = t, x.copy()
        while k_out < outputs.size and outputs[k_out] <= 0.0:
            t_done.append(float(outputs[k_out]))
            x_done.append(x.copy())
            k_out += 1
        while t < t_end and t_end - t > 1e-15 * t_end:
            h = min(h, t_end - t)
            if h < limits.min_step_factor * max(abs(t), t_end) and last_bad is not None:
                t_bad, x_bad, u_bad, xdot = last_bad
                raise IntegrationStop(
                    f"{at(t)}: the derivative is not finite just after (at t = {t_bad:.9g} s) "
                    f"in {_listed(x_names, ~np.isfinite(xdot))}: "
                    f"{likely_cause(model, x_bad, u_bad, p)}"
                )
            if h < limits.min_step_factor * max(abs(t), t_end):
                raise IntegrationStop(
                    f"{at(t)}: the step size fell to {h:.3g} s (the floor is "
                    f"{limits.min_step_factor:g} x {max(abs(t), t_end):g} s): the equations are "
                    f"stiff or singular near this state ({_fastest(x_names, x)}); check the "
                    "parameters, the initial state and the inputs, or loosen rtol/atol"
                )
            if steps + rejected >= max_steps:
                raise IntegrationStop(
                    f"{at(t)}: the step limit of {max_steps} steps is reached "
                    f"(last step {h:.3g} s; {_fastest(x_names, x)})"
                )
            wall = time.perf_counter() - wall0
            if limits.wall_seconds is not None and wall > limits.wall_seconds:
                raise IntegrationStop(
                    f"{at(t)}: the wall-clock limit of {limits.wall_seconds:g} s is reached "
                    f"({steps} steps; raise the limit or shorten the duration)"
                )
            if sigint.received:  # a Ctrl-C whose exception a CasADi call dropped
                raise KeyboardInterrupt
            if progress is not None and time.perf_counter() - last_report >= 1.0:
                last_report = time.perf_counter()
                progress(t, steps, wall)
            try:
                x_new, err, K = _dopri_step(f, t, x, h)
            except _Bad as bad:
                t_bad, x_bad, u_bad, xdot = bad.args
                if t_bad == t and np.array_equal(x_bad, x):  # at the accepted state itself
                    raise IntegrationStop(
                        f"{at(t)}: the derivative is not finite in "
                        f"{_listed(x_names, ~np.isfinite(xdot))}: "
                        f"{likely_cause(model, x, u_bad, p)}"
                    ) from None
                e, last_bad = math.inf, bad.args
            else:
                last_bad = None
                scale = atol + rtol * np.maximum(np.abs(x), np.abs(x_new))
                e = float(np.sqrt(np.mean((err / scale) ** 2)))
                if not math.isfinite(e):
                    e = math.inf
            if e <= 1.0:
                t_new = t + h if t_end - (t + h) > 1e-15 * t_end else t_end
                x_step = x_new
                if project is not None:
                    x_step, moved = project(x_new)
                    largest = max(largest, moved)
                while k_out < outputs.size and outputs[k_out] < t_new:
                    theta = (outputs[k_out] - t) / h
                    xo = dense_state(x, K, h, theta)
                    if project is not None:
                        xo, _ = project(xo)
                    t_done.append(float(outputs[k_out]))
                    x_done.append(xo)
                    k_out += 1
                t, x = t_new, x_step
                steps += 1
                ts.append(t)
                xs.append(x.copy())
                recent_h.append(h)
                big = ~(np.abs(x) <= limits.max_state)
                if big.any():
                    raise IntegrationStop(
                        f"{at(t)}: the state diverges in {_listed(x_names, big)} "
                        f"(beyond {limits.max_state:g}): check the inputs (a feedback gain "
                        "too high?), the initial speeds and the parameters"
                    )
                if stop is not None and stop(t, x):
                    stopped = True
                    break
                if len(recent_h) == 1000:
                    needed = (t_end - t) / (sum(recent_h) / len(recent_h))
                    recent_h.clear()
                    if needed > max_steps - steps - rejected:
                        raise IntegrationStop(
                            f"{at(t)}: at the current step size ({h:.3g} s) the run would need "
                            f"~{needed:.2g} more steps (limit {max_steps}): "
                            f"{_fastest(x_names, x)}; check the initial speeds, the "
                            "inputs' size and the parameters, or shorten the duration"
                        )
            else:
                rejected += 1
            grow = 0.9 * e**-0.2 if 0 < e < math.inf else (5.0 if e == 0 else 0.2)
            h = min(h_max, h * min(5.0, max(0.2, grow)))
    except IntegrationStop as exc:
        reason = str(exc)
    except (ArithmeticError, ValueError) as exc:
        reason = f"{at(t)}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
    except KeyboardInterrupt:
        reason, interrupted = f"{at(t)}: interrupted (Ctrl-C)", True
    except SystemError:  # the interrupt raised inside a CasADi call, surfacing as this
        if not sigint.received:
            raise
        reason, interrupted = f"{at(t)}: interrupted (Ctrl-C)", True
    finally:
        sigint.restore()
    if not t_done or t_done[-1] < t:  # the end of the run is always a row
        t_done.append(t)
        x_done.append(x.copy())
    return Trajectory(
        np.array(ts),
        np.array(xs),
        largest,
        np.array(t_done),
        np.array(x_done),
        reason,
        interrupted,
        stopped,
        steps,
        rejected,
    )


class _SigintFlag:
    """SIGINT during :func:`simulate`: remembered, and raised as KeyboardInterrupt.

    CasADi can catch the KeyboardInterrupt a handler raises inside a call and drop it;
    the flag still ends the run at the next step. Installed in the main thread only (the
    one Python delivers signals to), the previous handler restored afterwards.
    """

    def __init__(self) -> None:
        import signal
        import threading

        self.received = False
        self.previous: Any = None
        if threading.current_thread() is threading.main_thread():
            self.previous = signal.signal(signal.SIGINT, self._handle)

    def _handle(self, _signum: int, _frame: Any) -> None:
        self.received = True
        raise KeyboardInterrupt

    def restore(self) -> None:
        import signal

        if self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)
            self.previous = None


def _fastest(names: list[str], x: np.ndarray) -> str:
    """``the largest state entry is link1_d = 1e+08``: a hint at what drives the steps."""
    if not x.size or not np.any(np.isfinite(x)):
        return "the state is not finite"
    k = int(np.nanargmax(np.abs(x)))
    return f"the largest state entry is {names[k]} = {x[k]:.3g}"
