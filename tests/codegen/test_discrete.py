"""The MPC stage functions of soagen.codegen.discrete (issue 17), against independent computations.

- ``step`` against RK4 written out here in numpy on numeric calls of the model's
  ``ode_ind`` / ``ode`` (1e-12 relative; measured 0: the same operations in the same order);
- ``step_jac``'s A, B against central finite differences (step 1e-6) of that numpy step
  (1e-6; measured 1.6e-11 cart, 1.0e-10 pendulum, 3.8e-10 two-arm box) and against
  CasADi's own ``jacobian`` of the RK4 step expanded into one SX graph (1e-12; measured
  7.8e-16 cart, 1.4e-16 pendulum);
- ``outputs_jac`` against the model's ``outputs`` and finite differences (a tree with
  derived outputs);
- the RTI controller of examples/mpc_rti_two_wheeled_cart.py, short, in a fresh
  interpreter that never imports soagen, on a folder written with the MPC functions.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from functools import cache
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from soagen.codegen.build import BuiltModel, build_model
from soagen.codegen.discrete import (
    discrete_specs,
    heavy_rows,
    mpc_functions,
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
    x_next = numpy_rk4(lambda z: ode(z, u_s, p), x_s, H)  # the formula again, on SX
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


def test_specs_of_a_model_without_outputs() -> None:
    """The cart has no derived outputs: no outputs_jac; the specs name x_ind and h."""
    topology, built, _ = model("two_wheeled_cart")
    assert "outputs_jac" not in mpc_functions(built, topology, H)
    specs = {s.name: s for s in discrete_specs(built, topology, H)}
    assert set(specs) == {"ode_jac", "step", "step_jac"}
    assert specs["step"].inputs == ("x_ind", "u", "p")
    assert "h = 0.05 s" in specs["step"].doc


def test_closed_chain_outputs_see_the_dependent_velocities() -> None:
    """For an ode_ind model, outputs_jac evaluates the outputs at qd = N(q) qd_ind.

    The five-bar with an output of a dependent joint's rate: y = outputs(q, N qd_ind)
    with N from velocity_map (1e-14), and C = dy/dx_ind against central differences.
    """
    text = (EXAMPLES / "five_bar.yaml").read_text(encoding="utf-8")
    topology = parse_topology(text + '\noutputs:\n  rate: "left_lower_d + 0.5 * pin"\n', "f.yaml")
    built = build_model(topology)
    stages = mpc_functions(built, topology, H)
    x, u = np.zeros(7), np.array([0.3, -0.2])
    n_q = 5
    x[n_q:] = [0.7, -0.4]  # the independent rates (right_upper, pin)
    y, C, _ = (np.asarray(v) for v in stages["outputs_jac"](x, u, []))
    N = np.asarray(built.functions["velocity_map"](x[:n_q], []))
    qd = N @ x[n_q:]
    y_ref = numeric(built.functions["outputs"])(x[:n_q], qd, u, [])
    assert abs(y[0, 0] - (qd[1] + 0.5 * x[4])) <= 1e-14 and relative(y.ravel(), y_ref) <= 1e-14
    assert abs(qd[1]) > 0.1  # a dependent rate that really moves

    def y_of(z: np.ndarray) -> float:
        qd_z = np.asarray(built.functions["velocity_map"](z[:n_q], [])) @ z[n_q:]
        return float(numeric(built.functions["outputs"])(z[:n_q], qd_z, u, [])[0])

    fd = np.array([(y_of(x + e) - y_of(x - e)) / 2e-6 for e in 1e-6 * np.eye(7)])
    assert relative(C.ravel(), fd) <= 1e-7


@pytest.mark.parametrize("h", [0.0, -0.01, float("nan")])
def test_the_step_must_be_positive(h: float) -> None:
    topology, built, _ = model("pendulum_outputs")
    with pytest.raises(ValueError, match="positive"):
        mpc_functions(built, topology, h)


def direct_calls(f: ca.Function) -> list[str]:
    """The functions an MX function calls, in the order of its calls."""
    return [f.instruction_MX(k).which_function().name() for k in range(f.n_instructions())
            if f.instruction_id(k) == ca.OP_CALL]  # fmt: skip


def test_stage_function_sizes_and_names() -> None:
    """Named inputs and outputs, dense Jacobians of the stage state's size."""
    _, _, stages = model("two_wheeled_cart")
    f = stages["step_jac"]
    assert f.name_in() == ["x_ind", "u", "p"] and f.name_out() == ["x_next", "A", "B"]
    assert f.size_out("A") == (15, 15) and f.size_out("B") == (15, 2)
    assert f.sparsity_out(1).is_dense() and f.sparsity_out(2).is_dense()
    ode_jac = stages["ode_jac"]
    assert ode_jac.name() == "two_wheeled_cart_ode_jac"
    # ode_jac: one head (xdot, the light rows' Jacobian, the tape) and one reverse sweep
    # per acceleration row (the cart's 3 independent ones), each operation once in the C
    callees = ode_jac.find_functions(1)
    assert [g.name() for g in callees] == [
        "two_wheeled_cart_ode_jac_head", "two_wheeled_cart_ode_jac_tail"]  # fmt: skip
    assert all(g.is_a("SXFunction") for g in callees)
    assert direct_calls(ode_jac) == ["two_wheeled_cart_ode_jac_head"] + [
        "two_wheeled_cart_ode_jac_tail"] * 3  # fmt: skip
    inputs = [ca.SX.sym("x", 15), ca.SX.sym("u", 2), ca.SX.sym("p", 1)]
    xdot = state_function(model("two_wheeled_cart")[1]).expand()(*inputs)
    assert heavy_rows(xdot, inputs) == [12, 13, 14]  # the accelerations qdd_ind
    # step_jac holds no copy of the Jacobian: it calls ode_jac (four times)
    assert not f.is_a("SXFunction")
    assert direct_calls(f) == ["two_wheeled_cart_ode_jac"] * 4


CLOSED_LOOP = """
import json, sys
sys.path.insert(0, {examples!r})
import numpy as np
from pathlib import Path
import mpc_rti_two_wheeled_cart as mpc
log, rti, model = mpc.run(Path({folder!r}), {duration!r}, compiled=False)
assert "soagen" not in sys.modules, "the RTI example imported soagen"
out = {{k: np.asarray(v).tolist() for k, v in log.items()}}
out["bound_violation"] = rti.stats.bound_violation
out["qp_failures"] = rti.stats.qp_failures
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def cart_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The cart generated with the MPC functions of step 0.1 s (the example's tuning)."""
    from soagen.pipeline import generate

    folder = tmp_path_factory.mktemp("mpc") / "two_wheeled_cart"
    generate(EXAMPLES / "two_wheeled_cart.yaml", folder, mpc_step=0.1)
    return folder


def test_model_folder_lists_the_stage_functions(cart_folder: Path) -> None:
    """model.json: the mpc entry and each stage function with its doc, sizes and calls."""
    info = json.loads((cart_folder / "model.json").read_text(encoding="utf-8"))
    assert info["mpc"] == {"step": 0.1, "method": "rk4", "source": "ode_ind", "state": "x_ind",
                           "functions": ["ode_jac", "step", "step_jac"],
                           "split_above": 12000}  # fmt: skip
    for name in ("ode_jac", "step", "step_jac"):
        entry = info["functions"][name]
        assert entry["c_name"] == f"two_wheeled_cart_{name}"
        assert (cart_folder / entry["file"]).is_file()
        assert entry["doc"] and entry["instructions"] > 0
    assert info["functions"]["step_jac"]["outputs"] == {"x_next": [15, 1], "A": [15, 15],
                                                        "B": [15, 2]}  # fmt: skip
    assert info["functions"]["step_jac"]["calls"] == "ode_jac"
    header = (cart_folder / "two_wheeled_cart.h").read_text(encoding="utf-8")
    assert "int two_wheeled_cart_step_jac(" in header
    loaded = ca.Function.load(str(cart_folder / "two_wheeled_cart_step_jac.casadi"))
    _, built, _ = model("two_wheeled_cart")
    x, u = consistent_state("two_wheeled_cart", np.random.default_rng(RNG_SEED + 4))
    ode = numeric(state_function(built))
    expected = numpy_rk4(lambda z: ode(z, u, [0.2]), x, 0.1)
    assert relative(np.asarray(loaded(x, u, [0.2])[0]).ravel(), expected) <= 1e-12


def test_rti_example_balances_and_drives_the_cart_without_soagen(cart_folder: Path) -> None:
    """The RTI example's 5 s closed loop reaches the target, without soagen.

    examples/mpc_rti_two_wheeled_cart.py in CasADi's virtual machine (no gcc), in a fresh
    interpreter that never imports soagen: final errors within the IPOPT example's (0.004
    cm, 1e-5 rad, 6e-4 rad; measured 2.4e-4 cm, 2.8e-6 rad, 3.0e-5 rad), every input
    within |tau| <= 4 N m, every QP converged.
    """
    script = CLOSED_LOOP.format(examples=str(EXAMPLES), folder=str(cart_folder), duration=5.0)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          check=True, timeout=600)  # fmt: skip
    log = json.loads(done.stdout.strip().splitlines()[-1])
    assert len(log["solve_s"]) == 250
    tau = np.array(log["tau1"] + log["tau2"])
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= 4.0 + 1e-9)
    assert np.all(np.array(log["bound_violation"]) <= 1e-9)
    assert log["qp_failures"] == 0
    x_error = abs(log["x"][-1] - 1.0)
    heading_error = abs(log["heading"][-1] - 0.5)
    pitch = abs(log["pitch"][-1])
    assert np.isfinite([x_error, heading_error, pitch]).all()
    assert x_error <= 0.004e-2 and heading_error <= 1e-5 and pitch <= 6e-4
    assert np.max(log["pitch"]) < 0.6  # balanced throughout (it peaks near 0.55 rad)


@pytest.mark.parametrize("value", ["0", "-0.1", "nan", "inf", "abc"])
def test_cli_refuses_a_step_that_is_not_a_positive_number(value: str) -> None:
    """``soagen generate --mpc-step`` takes a positive finite number of seconds (exit 2)."""
    done = subprocess.run(
        [sys.executable, "-m", "soagen.cli", "generate", str(EXAMPLES / "five_bar.yaml"),
         "--out", "unused", "--mpc-step", value],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert "--mpc-step" in done.stderr and not Path("unused").exists()


BOX_LOOP = """
import json, sys
sys.path.insert(0, {examples!r})
import numpy as np
from pathlib import Path
import mpc_rti_two_arms_box as mpc
log, rti, model = mpc.run(Path({folder!r}), {duration!r}, horizon={horizon!r}, compiled=False)
assert "soagen" not in sys.modules, "the RTI example imported soagen"
out = {{k: np.asarray(v).tolist() for k, v in log.items()}}
out["errors"] = mpc.tracking_errors(log)
out["bound_violation"] = rti.stats.bound_violation
out["qp_failures"] = rti.stats.qp_failures
print(json.dumps(out))
"""


def test_rti_example_lifts_the_box_held_by_two_arms_without_soagen(tmp_path: Path) -> None:
    """A closed chain: examples/mpc_rti_two_arms_box.py, short (0.6 s, 5 stages), no soagen.

    The box follows the lift (3 cm of its 5 cm by 0.6 s) to within 0.5 mm (measured 0.05
    mm over the example's 10 stages), stays level to 1e-3 rad and on the closure to 1e-9;
    every QP converged, every torque within 40 N m.
    """
    from soagen.pipeline import generate

    folder = tmp_path / "two_arms_box_mpc"
    generate(EXAMPLES / "two_arms_box_mpc.yaml", folder, mpc_step=0.05)
    script = BOX_LOOP.format(examples=str(EXAMPLES), folder=str(folder), duration=0.6, horizon=5)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          check=True, timeout=600)  # fmt: skip
    log = json.loads(done.stdout.strip().splitlines()[-1])
    assert len(log["solve_s"]) == 12 and log["qp_failures"] == 0
    tau = np.array(log["tau"])
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= 40.0 + 1e-9)
    assert np.all(np.array(log["bound_violation"]) <= 1e-9)
    worst, tilt, _ = log["errors"]
    assert np.isfinite([worst, tilt]).all() and worst <= 0.5e-3 and tilt <= 1e-3, (worst, tilt)
    lift = np.array(log["box"])[-1, 2]
    assert lift > 0.025  # it moved: the reference is at 3.27 cm by 0.6 s
    assert np.max(log["closure"]) <= 1e-9
