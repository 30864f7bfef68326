"""The checks themselves: a model broken on purpose must fail every check that can see it.

Each mutation breaks only the generated side; the reference always gets the true
topology:

* ``nan``: entry 0 of ``fd``'s qdd and the same entry of ``ode``'s xdot are NaN (the
  other outputs untouched), which Python's ``max`` used to drop;
* ``mass``: one link 1 % heavier in the topology the model is built from;
* ``bias``: the sign of one joint's bias force C_k flipped (the first actuated joint:
  every function with an input tau or u is called with tau_k + 2 C_k(q, qd), which is
  M qdd + C - 2 C_k e_k = T, and ``bias`` returns -C_k);
* ``grasp``: the last load's first grasp 2 mm off along its x axis (the load's mass
  and its other grasps move with it relative to the carrying tip);
* ``lock``: the first pseudo joint's lock row zeroed while the model is built (the
  analysis then drops it as redundant: that pseudo joint moves freely in the model).

Which check catches which mutation, and the errors reached (worst relative difference;
``inf``: a non-finite value or a wrong set of NaN entries). Each case also runs the
unbroken model, which must pass the same check at the same tolerance:

* ``soagen validate`` (3 states, 0.05 s, tol 1e-8), exit 1 on: nan, mass, bias
  (double_pendulum, five_bar, two_wheeled_cart), grasp (five_bar, two_wheeled_cart),
  lock (two_wheeled_cart, two_arms_bar); exit 0 on every unbroken model.
* Kane (two_wheeled_cart, 5 states, tol 1e-12; unbroken 1.9e-14): nan inf, mass
  1.5e-2, bias 52, grasp inf (the individual lateral forces are no longer NaN: the
  moved wheel changes the self-stress), lock 34.
* KKT qdd and closure residual (3 states, tol 1e-9; unbroken <= 1.6e-13): five_bar nan
  inf, mass 6.3e-4, bias 4.5e-2, grasp 1.9e-3 (closure residual only: the pin body has
  no mass); two_arms_box grasp 1.3e-2; two_arms_bar lock 1.0; two_wheeled_cart lock 1.9.
* Pinocchio qdd (3 states, tol 1e-9; unbroken <= 3.5e-14): five_bar nan inf, mass
  2.5e-4, bias 5.8e-2; two_arms_box grasp 2.3e-2; two_arms_bar lock 0.63. (A grasp
  moved on the massless pin body of five_bar is invisible to qdd at consistent states:
  the velocity rows use the actual tip positions.)
* energy of the reference along 0.5 s of the generated ode (tol 1e-8; unbroken <=
  2.4e-12): double_pendulum nan inf, mass 3.1e-4, bias 1.1; five_bar nan inf, mass
  1.7e-3, bias 0.14; two_arms_box grasp 7.3e-4; two_wheeled_cart lock 0.45.

``pytest -s`` prints the errors. Also here: validate fails when the indeterminate
entries are wrong (too many, too few, named but not NaN, NaN but not named; base
wrenches of five_bar, pseudo-joint torques of the cart), and validate's argument checks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from functools import cache

import casadi as ca
import numpy as np
import pytest

import soagen.codegen.reactions as reactions_module
from soagen.cli import main
from soagen.codegen.build import BuiltModel, build_model
from soagen.model.expressions import evaluate_float
from soagen.model.parse import load_topology
from soagen.model.topology import Topology
from soagen.validate import validate
from tests.conftest import EXAMPLES
from tests.reference_checks import (
    energy_error,
    kane_cart_error,
    kkt_error,
    pinocchio_error,
)

# --------------------------------------------------------------------------- mutations


def _symbols(f: ca.Function) -> list[ca.MX]:
    """Symbolic inputs shaped as ``f``'s (MX: calls any function, SX or MX)."""
    return f.mx_in()


def nan_output(topology: Topology) -> BuiltModel:
    """The true model with qdd[0] of ``fd`` and the same entry of ``ode``'s xdot NaN."""
    built = build_model(topology)
    F = dict(built.functions)
    n_q = len(topology.position_names)
    for name, entry in (("fd", 0), ("ode", n_q)):
        f = F[name]
        args = _symbols(f)
        outs = f.call(args)
        poison = np.zeros(outs[0].shape)
        poison[entry] = np.nan
        outs[0] = outs[0] + poison
        F[name] = ca.Function(name, args, outs, f.name_in(), f.name_out())
    return replace(built, functions=F)


def heavier_link(topology: Topology, factor: float = 1.01) -> BuiltModel:
    """The model of ``topology`` with its heaviest link's mass times ``factor``."""
    env = topology.parameter_defaults
    masses = [
        (evaluate_float(link.mass, env), a, k)
        for a, arm in enumerate(topology.arms)
        for k, link in enumerate(arm.links)
    ]
    mass, a, k = max(masses)
    arms = list(topology.arms)
    links = list(arms[a].links)
    links[k] = replace(links[k], mass=mass * factor)
    arms[a] = replace(arms[a], links=tuple(links))
    return build_model(replace(topology, arms=tuple(arms)))


def bias_flipped(topology: Topology) -> BuiltModel:
    """The true model with the sign of the first actuated joint's bias force flipped."""
    built = build_model(topology)
    F = dict(built.functions)
    state = list(topology.state_dofs)
    k = state.index(topology.actuated_dofs[0])  # input 0 drives state entry k
    bias, n_q = F["bias"], len(topology.position_names)

    def shifted(tau: ca.MX, q: ca.MX, qd: ca.MX, p: ca.MX) -> ca.MX:
        e = np.zeros(tau.shape)
        e[0] = 2.0
        return tau + e * bias(q, qd, p)[k]

    for name, f in built.functions.items():
        names = list(f.name_in())
        args = _symbols(f)
        new = list(args)
        if name == "bias":
            c = f.call(args)[0]
            flip = np.ones(c.shape)
            flip[k] = -1.0
            F[name] = ca.Function(name, args, [c * flip], names, f.name_out())
            continue
        if {"tau", "q", "qd", "p"} <= set(names):
            q, qd, p = (args[names.index(n)] for n in ("q", "qd", "p"))
            new[names.index("tau")] = shifted(args[names.index("tau")], q, qd, p)
        elif {"u", "x", "p"} <= set(names):
            x, p = args[names.index("x")], args[names.index("p")]
            new[names.index("u")] = shifted(args[names.index("u")], x[:n_q], x[n_q:], p)
        else:
            continue
        F[name] = ca.Function(name, args, f.call(new), names, f.name_out())
    return replace(built, functions=F)


def grasp_moved(topology: Topology, shift: float = 0.002) -> BuiltModel:
    """The model with the last load's first grasp ``shift`` (m) along its x axis.

    The load (its mass and its other grasps, placed in its frame) moves with that grasp
    relative to the carrying tip. Only the position-level closure and the load's inertia
    see it: soagen's and the references' velocity rows use the actual tip positions.
    """
    loads = list(topology.loads)
    grasps = list(loads[-1].grasps)
    g = grasps[0]
    x = evaluate_float(g.position[0], topology.parameter_defaults) + shift
    grasps[0] = replace(g, position=(x, *g.position[1:]))
    loads[-1] = replace(loads[-1], grasps=tuple(grasps))
    return build_model(replace(topology, loads=tuple(loads)))


def lock_dropped(topology: Topology) -> BuiltModel:
    """The model built with the first pseudo joint's lock row zeroed (lock dropped)."""
    original = reactions_module.with_pseudo_locks

    def without_first_lock(*args: object, **kwargs: object):  # type: ignore[no-untyped-def]
        rows = original(*args, **kwargs)
        G = ca.SX(rows.G)
        G[0, :] = 0
        return replace(rows, G=G)

    reactions_module.with_pseudo_locks = without_first_lock
    try:
        return build_model(topology)
    finally:
        reactions_module.with_pseudo_locks = original


MUTATIONS: dict[str, Callable[[Topology], BuiltModel]] = {
    "none": build_model,
    "nan": nan_output,
    "mass": heavier_link,
    "bias": bias_flipped,
    "grasp": grasp_moved,
    "lock": lock_dropped,
}


@cache
def topology(example: str) -> Topology:
    return load_topology(EXAMPLES / f"{example}.yaml")


@cache
def mutated(example: str, mutation: str) -> BuiltModel:
    """The model of ``example`` broken by ``mutation`` (cached across the checks)."""
    return MUTATIONS[mutation](topology(example))


def cases(table: dict[str, tuple[str, ...]]) -> list[tuple[str, str]]:
    """(example, mutation) pairs, the unbroken model of each example first."""
    return [(e, m) for e, ms in table.items() for m in ("none", *ms)]


def check_verdict(error: float, tol: float, mutation: str) -> None:
    """The unbroken model passes at ``tol``; a broken one must not (NaN counts as fail)."""
    print(f"{mutation}: {error:.3e}")
    if mutation == "none":
        assert error <= tol, f"unbroken model: {error:.3e} > {tol:.1e}"
    else:
        assert not error <= tol, f"{mutation} not caught: {error:.3e} <= {tol:.1e}"


# --------------------------------------------------------------------------- the checks

VALIDATE_CASES = cases(
    {
        "double_pendulum": ("nan", "mass", "bias"),
        "five_bar": ("nan", "mass", "bias", "grasp"),
        "two_wheeled_cart": ("nan", "mass", "bias", "grasp", "lock"),
        "two_arms_bar": ("lock",),
    }
)


@pytest.mark.parametrize(("example", "mutation"), VALIDATE_CASES)
def test_validate_exits_1_on_a_broken_model(
    example: str, mutation: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``soagen validate`` (3 states, a 0.05 s trajectory, tol 1e-8) on the broken model.

    The model validate gets comes from ``soagen.pipeline.build_checked``, patched to
    return the broken one; the reference is built from the file as always.
    """
    monkeypatch.setattr("soagen.pipeline.build_checked", lambda t: mutated(example, mutation))
    args = ["validate", str(EXAMPLES / f"{example}.yaml"), "--states", "3", "--duration", "0.05"]
    status = main(args)
    out = capsys.readouterr().out
    print(out)
    assert status == (0 if mutation == "none" else 1), out
    assert ("PASS" if mutation == "none" else "FAIL") in out


@pytest.mark.parametrize("mutation", ["none", "nan", "mass", "bias", "grasp", "lock"])
def test_kane_cart_check_sees_the_mutation(mutation: str) -> None:
    """tests/reference_checks.kane_cart_error, 5 random states, tol 1e-12 (h = 0.2)."""
    error = kane_cart_error(mutated("two_wheeled_cart", mutation).functions, 0.2, seed=20, n=5)
    check_verdict(error, 1e-12, mutation)


KKT_CASES = cases(
    {
        "five_bar": ("nan", "mass", "bias", "grasp"),
        "two_arms_box": ("grasp",),
        "two_arms_bar": ("lock",),
        "two_wheeled_cart": ("lock",),
    }
)


@pytest.mark.parametrize(("example", "mutation"), KKT_CASES)
def test_kkt_check_sees_the_mutation(example: str, mutation: str) -> None:
    """The generated qdd against the KKT solution (reference.numeric_closure), 3 states, 1e-9."""
    error = kkt_error(topology(example), mutated(example, mutation), seed=1, n=3)
    check_verdict(error, 1e-9, mutation)


PINOCCHIO_CASES = cases(
    {"five_bar": ("nan", "mass", "bias"), "two_arms_box": ("grasp",), "two_arms_bar": ("lock",)}
)


@pytest.mark.parametrize(("example", "mutation"), PINOCCHIO_CASES)
def test_pinocchio_check_sees_the_mutation(example: str, mutation: str) -> None:
    """The generated qdd against Pinocchio's constraintDynamics, 3 states, tol 1e-9."""
    error = pinocchio_error(topology(example), mutated(example, mutation), seed=2, n=3)
    check_verdict(error, 1e-9, mutation)


ENERGY_CASES = cases(
    {
        "double_pendulum": ("nan", "mass", "bias"),
        "five_bar": ("nan", "mass", "bias"),
        "two_arms_box": ("grasp",),
        "two_wheeled_cart": ("lock",),
    }
)


@pytest.mark.parametrize(("example", "mutation"), ENERGY_CASES)
def test_energy_check_sees_the_mutation(example: str, mutation: str) -> None:
    """The reference's energy along 0.5 s of the generated ode (u = 0), tol 1e-8."""
    error = energy_error(topology(example), mutated(example, mutation))
    check_verdict(error, 1e-8, mutation)


def test_the_mutations_change_the_model() -> None:
    """Each mutation really changes the five-bar's fd or closure at a state (no no-op)."""
    t = topology("five_bar")
    rng = np.random.default_rng(3)
    q, qd, tau = rng.normal(size=5) * 0.1, rng.normal(size=5), rng.normal(size=2)
    p = [par.default for par in t.parameters]

    def outputs(mutation: str) -> np.ndarray:
        F = mutated("five_bar", mutation).functions
        return np.r_[F["fd"](q, qd, tau, p).full().ravel(), F["closure"](q, p)[0].full().ravel()]

    unbroken = outputs("none")
    for mutation in ("nan", "mass", "bias", "grasp"):
        changed = outputs(mutation)
        assert not np.allclose(changed, unbroken, rtol=1e-6, atol=1e-9), mutation
    assert math.isnan(outputs("nan")[0])


# --------------------------------------------------------------------------- validate's arguments


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--states=-3"], "--states -3: give at least 1 random state"),
        (["--states", "0"], "--states 0: give at least 1 random state"),
        (["--duration=-1"], "--duration -1: give a finite trajectory length >= 0 s"),
        (["--duration", "nan"], "--duration nan: give a finite trajectory length >= 0 s"),
        (["--tol", "nan"], "--tol nan: give a finite tolerance > 0"),
        (["--tol=-1e-8"], "--tol -1e-08: give a finite tolerance > 0"),
        (["--tol", "inf"], "--tol inf: give a finite tolerance > 0"),
    ],
)
def test_validate_refuses_bad_arguments(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """One line on stderr, exit 2, before anything is built."""
    assert main(["validate", str(EXAMPLES / "double_pendulum.yaml"), *args]) == 2
    captured = capsys.readouterr()
    assert captured.err == f"soagen validate: {message}\n" and captured.out == ""


def _base_wrenches_nan_at(built: BuiltModel, row: int, arm: int) -> BuiltModel:
    """``built`` with base_wrenches[row, arm] NaN (a reaction wrongly made indeterminate)."""
    f = built.functions["base_wrenches"]
    args = f.mx_in()
    out = f.call(args)
    poison = np.zeros(out[0].shape)
    poison[row, arm] = np.nan
    wrapped = ca.Function(f.name(), args, [out[0] + poison], f.name_in(), f.name_out())
    return replace(built, functions={**built.functions, "base_wrenches": wrapped})


def test_validate_requires_exactly_the_named_indeterminate_entries() -> None:
    """Five-bar (tz, fx, fy of each base determinate; tx, ty, fz indeterminate).

    Too many (a determinate entry NaN and named): the reference finds no self-stress
    moving it. Named but not NaN: fails. NaN but not named: fails. Too few named (one
    indeterminate name dropped, still NaN): fails.
    """
    t = topology("five_bar")
    built = mutated("five_bar", "none")
    assert "F_base.left.tz" not in built.indeterminate
    assert "F_base.left.tx" in built.indeterminate
    cases = {
        "too many": replace(
            _base_wrenches_nan_at(built, 2, 0),
            indeterminate=(*built.indeterminate, "F_base.left.tz"),
        ),
        "named, not NaN": replace(built, indeterminate=(*built.indeterminate, "F_base.left.tz")),
        "NaN, not named": _base_wrenches_nan_at(built, 2, 0),
        "too few": replace(
            built, indeterminate=tuple(n for n in built.indeterminate if n != "F_base.left.tx")
        ),
    }
    reasons = {
        "too many": "determinate in the reference",
        "named, not NaN": "not NaN in the model",
        "NaN, not named": "non-finite value in the generated model",
        "too few": "non-finite value in the generated model",
    }
    assert validate(t, built, states=2, duration=0.0).worst() < 1e-12
    for case, broken in cases.items():
        result = validate(t, broken, states=2, duration=0.0)
        assert result.failed(1e-8), case
        assert any(reasons[case] in why for why in result.problems.values()), (
            case,
            result.problems,
        )


def test_validate_requires_the_named_pseudo_torques_indeterminate() -> None:
    """The cart: T_pseudo of pz_left is determinate; NaN and named, validate fails."""
    t = topology("two_wheeled_cart")
    built = mutated("two_wheeled_cart", "none")
    names = [t.dof_names[k] for k in t.pseudo_dofs]
    assert "T_pseudo.pz_left" not in built.indeterminate
    assert "T_pseudo.py_left" in built.indeterminate
    f = built.functions["pseudo_torques"]
    args = f.mx_in()
    poison = np.zeros(f.size_out(0))
    poison[names.index("pz_left")] = np.nan
    wrapped = ca.Function(f.name(), args, [f.call(args)[0] + poison], f.name_in(), f.name_out())
    broken = replace(
        built,
        functions={**built.functions, "pseudo_torques": wrapped},
        indeterminate=(*built.indeterminate, "T_pseudo.pz_left"),
    )
    assert validate(t, built, states=2, duration=0.0).worst() < 1e-12
    result = validate(t, broken, states=2, duration=0.0)
    assert result.failed(1e-8)
    assert "determinate in the reference" in result.problems["pseudo-joint torques"]
