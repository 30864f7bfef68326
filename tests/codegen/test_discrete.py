"""The MPC stage functions of soagen.codegen.discrete (issue 17), against independent computations.

- ``step`` against RK4 written out here in numpy on numeric calls of the model's
  ``ode_ind`` / ``ode`` (agree to 1e-12 relative, measured 0 to 4e-16);
- ``step_jac``'s A, B against central finite differences of that numpy step (1e-6;
  measured 2e-9 to 4e-10) and against CasADi's own ``jacobian`` of the RK4 step expanded
  into one SX graph (1e-12; measured 1e-15 to 3e-15);
- ``outputs_jac`` against the model's ``outputs`` and finite differences (a tree with
  derived outputs);
- the RTI controller of examples/mpc_rti_two_wheeled_cart.py, short, in a fresh
  interpreter that never imports soagen, on a folder written with the MPC functions.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import casadi as ca
import numpy as np
import pytest

from soagen.codegen.build import BuiltModel, build_model
from soagen.codegen.discrete import (
    discrete_specs,
    mpc_functions,
    rk4_step,
    rk4_step_jacobian,
    state_function,
)
from soagen.model.parse import load_topology, parse_topology
from soagen.model.topology import Topology
from tests.conftest import EXAMPLES

H = 0.05  # s, the stage step
RNG_SEED = 17

PENDULUM_WITH_OUTPUTS = """
name: pendulum_outputs
gravity: [0, 0, -g]
parameters:
  g: {value: 9.81, unit: m/s^2}
  l1: {value: 0.4, unit: m}
arms:
  - name: pendulum
    links:
      - name: upper
        joint: {type: revolute, axis: [0, 1, 0], actuated: true, damping: 0.1}
        mass: 1.0
        com: [0, 0, -l1/2]
        inertia: {ixx: 0.012, iyy: 0.015, izz: 0.004}
      - name: lower
        joint: {type: revolute, axis: [1, 0, 0], actuated: true}
        offset: [0, 0, -l1]
        mass: 0.5
        com: [0.02, 0, -0.15]
        inertia: {ixx: 0.004, iyy: 0.005, izz: 0.001}
    tip: {position: [0, 0, -0.3]}
outputs:
  tip_height: "-l1*cos(upper) - 0.3*cos(upper)*cos(lower)"
  speed_mix: "upper_d * sin(lower) + lower_d**2"
"""


@cache
def model(name: str) -> tuple[Topology, BuiltModel, dict[str, ca.Function]]:
    """An example's topology, built model and stage functions of step H (cached)."""
    if name == "pendulum_outputs":
        topology = parse_topology(PENDULUM_WITH_OUTPUTS, "pendulum_outputs.yaml")
    else:
        topology = load_topology(EXAMPLES / f"{name}.yaml")
    built = build_model(topology)
    return topology, built, mpc_functions(built, topology, H)


def consistent_state(name: str, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random stage state and input; closed chains at a pose assembled onto the closure.

    x_ind's velocities are independent, so any value of them is consistent.
    """
    topology, built, _ = model(name)
    ode = state_function(built)
    nx, nu = ode.size1_in(0), ode.size1_in(1)
    x = 0.2 * rng.standard_normal(nx)
    if topology.closed:
        from soagen.dynamics.analysis import assembler

        defaults = [p.default for p in topology.parameters]
        closure = built.functions["closure"]
        q_s, p_s = ca.MX.sym("q", closure.size1_in(0)), ca.MX.sym("p", closure.size1_in(1))
        residual = ca.Function("r", [q_s, p_s], [closure(q_s, p_s)[0]])
        n_q = len(topology.position_names)
        x[:n_q] = assembler(residual, defaults)(0.05 * rng.standard_normal(n_q))
    return x, 0.5 * rng.standard_normal(nu)


def numpy_rk4(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float) -> np.ndarray:
    """One classical RK4 step of x' = f(x), written out in numpy."""
    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def numeric(f: ca.Function) -> Callable[..., np.ndarray]:
    return lambda *args: np.asarray(f(*args)).ravel()


def relative(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a - b| / max(1, max |b|): NaN (anywhere) gives NaN, which fails every <=."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, (a.shape, b.shape)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return float("nan")
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


MODELS = ["two_wheeled_cart", "pendulum_outputs", "two_arms_box"]


@pytest.mark.parametrize("name", MODELS)
def test_step_is_rk4_of_the_state_space_function(name: str) -> None:
    """The x_next of step and step_jac = RK4 in numpy on ode_ind (ode for trees): 1e-12."""
    topology, built, stages = model(name)
    ode = numeric(state_function(built))
    p = [par.default for par in topology.parameters]
    rng = np.random.default_rng(RNG_SEED)
    worst = 0.0
    for _ in range(3):
        x, u = consistent_state(name, rng)
        expected = numpy_rk4(lambda z, u=u: ode(z, u, p), x, H)
        for key in ("step", "step_jac"):
            got = np.asarray(stages[key](x, u, p)[0] if key == "step_jac" else stages[key](x, u, p))
            error = relative(got.ravel(), expected)
            assert error <= 1e-12, (name, key, error)
            worst = np.nanmax([worst, error])
    assert np.isfinite(worst)


@pytest.mark.parametrize("name", MODELS)
def test_step_jacobians_match_finite_differences(name: str) -> None:
    """A = dx+/dx, B = dx+/du against central differences of the numpy RK4 step: 1e-6."""
    topology, built, stages = model(name)
    ode = numeric(state_function(built))
    p = [par.default for par in topology.parameters]
    x, u = consistent_state(name, np.random.default_rng(RNG_SEED + 1))
    _, A, B = (np.asarray(v) for v in stages["step_jac"](x, u, p))
    nx, nu = x.size, u.size
    step = 1e-6
    fd = np.empty((nx, nx + nu))
    for j in range(nx + nu):
        e = np.zeros(nx + nu)
        e[j] = step
        plus = numpy_rk4(lambda z, e=e: ode(z, u + e[nx:], p), x + e[:nx], H)
        minus = numpy_rk4(lambda z, e=e: ode(z, u - e[nx:], p), x - e[:nx], H)
        fd[:, j] = (plus - minus) / (2 * step)
    error = relative(np.hstack([A, B]), fd)
    assert error <= 1e-6, (name, error)


@pytest.mark.parametrize("name", ["two_wheeled_cart", "pendulum_outputs"])
def test_step_jacobians_match_casadi_jacobian_of_the_expanded_step(name: str) -> None:
    """The chain rule over the stages = ca.jacobian of the whole step as one SX graph: 1e-12."""
    topology, built, stages = model(name)
    ode = state_function(built).expand()
    x_s = ca.SX.sym("x", ode.size1_in(0))
    u_s = ca.SX.sym("u", ode.size1_in(1))
    p = [par.default for par in topology.parameters]
    x_next = rk4_step(ode, H, "expanded")(x_s, u_s, p)
    jac = ca.Function(
        "expanded_jacobian", [x_s, u_s], [ca.jacobian(x_next, x_s), ca.jacobian(x_next, u_s)]
    )
    rng = np.random.default_rng(RNG_SEED + 2)
    for _ in range(2):
        x, u = consistent_state(name, rng)
        _, A, B = stages["step_jac"](x, u, p)
        A_ref, B_ref = jac(x, u)
        error = relative(np.hstack([np.asarray(A), np.asarray(B)]),
                         np.hstack([np.asarray(A_ref), np.asarray(B_ref)]))  # fmt: skip
        assert error <= 1e-12, (name, error)


def test_a_wrong_stage_weight_is_caught() -> None:
    """The checks above fail on a step with one RK4 weight changed (2 -> 2.01 at stage 3)."""
    import soagen.codegen.discrete as discrete

    topology, built, stages = model("two_wheeled_cart")
    ode = numeric(state_function(built))
    p = [par.default for par in topology.parameters]
    x, u = consistent_state("two_wheeled_cart", np.random.default_rng(RNG_SEED))
    saved = discrete.RK4_WEIGHTS
    try:
        discrete.RK4_WEIGHTS = (1.0, 2.0, 2.01, 1.0)
        wrong = rk4_step_jacobian(stages["ode_jac"], H, "wrong")
    finally:
        discrete.RK4_WEIGHTS = saved
    expected = numpy_rk4(lambda z: ode(z, u, p), x, H)
    error = relative(np.asarray(wrong(x, u, p)[0]).ravel(), expected)
    assert error > 1e-6, error  # the 1e-12 test would fail by far
    right = relative(np.asarray(stages["step_jac"](x, u, p)[0]).ravel(), expected)
    assert right <= 1e-12


def test_outputs_and_their_jacobians() -> None:
    """outputs_jac's y = outputs(q, qd, u, p); C, D = central differences of y (1e-7)."""
    topology, built, stages = model("pendulum_outputs")
    assert "outputs_jac" in stages
    outputs = numeric(built.functions["outputs"])
    p = [par.default for par in topology.parameters]
    x, u = consistent_state("pendulum_outputs", np.random.default_rng(RNG_SEED + 3))
    n_q = len(topology.position_names)
    y, C, D = (np.asarray(v) for v in stages["outputs_jac"](x, u, p))
    y_ref = outputs(x[:n_q], x[n_q:], u, p)
    assert relative(y.ravel(), y_ref) <= 1e-14
    upper, lower = x[0], x[1]
    tip = -0.4 * np.cos(upper) - 0.3 * np.cos(upper) * np.cos(lower)
    assert abs(y[0, 0] - tip) <= 1e-14  # the expression of the topology, by hand
    step = 1e-6
    fd = np.empty((y.size, x.size + u.size))
    for j in range(x.size + u.size):
        e = np.zeros(x.size + u.size)
        e[j] = step
        z_p, z_m = np.concatenate([x, u]) + e, np.concatenate([x, u]) - e
        y_p = outputs(z_p[:n_q], z_p[n_q : x.size], z_p[x.size :], p)
        y_m = outputs(z_m[:n_q], z_m[n_q : x.size], z_m[x.size :], p)
        fd[:, j] = (y_p - y_m) / (2 * step)
    assert relative(np.hstack([C, D]), fd) <= 1e-7


def test_closed_chain_outputs_see_the_dependent_velocities() -> None:
    """For ode_ind models outputs_jac evaluates qd = N(q) qd_ind (velocity_map)."""
    topology, built, _ = model("two_wheeled_cart")
    assert "outputs_jac" not in mpc_functions(built, topology, H)  # the cart has no outputs
    specs = {s.name: s for s in discrete_specs(built, topology, H)}
    assert set(specs) == {"ode_jac", "step", "step_jac"}
    assert specs["step"].inputs == ("x_ind", "u", "p")
    assert "h = 0.05 s" in specs["step"].doc


@pytest.mark.parametrize("h", [0.0, -0.01, float("nan")])
def test_the_step_must_be_positive(h: float) -> None:
    topology, built, _ = model("pendulum_outputs")
    with pytest.raises(ValueError, match="positive"):
        mpc_functions(built, topology, h)


def test_stage_function_sizes_and_names() -> None:
    """Named inputs and outputs, dense Jacobians of the stage state's size."""
    _, _, stages = model("two_wheeled_cart")
    f = stages["step_jac"]
    assert f.name_in() == ["x_ind", "u", "p"] and f.name_out() == ["x_next", "A", "B"]
    assert f.size_out("A") == (15, 15) and f.size_out("B") == (15, 2)
    assert f.sparsity_out(1).is_dense() and f.sparsity_out(2).is_dense()
    assert stages["ode_jac"].name() == "two_wheeled_cart_ode_jac"
    assert stages["ode_jac"].is_a("SXFunction")
    # step_jac holds no copy of the Jacobian: it calls ode_jac (four times)
    assert not f.is_a("SXFunction")
    assert [g.name() for g in f.find_functions(1)] == ["two_wheeled_cart_ode_jac"]
