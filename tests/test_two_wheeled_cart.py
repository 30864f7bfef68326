"""The two-wheeled cart (docs/two_wheeled_cart.md) against an independent Kane model.

tests/peers/kane_cart.py derives the same cart with sympy.physics.mechanics (Kane's
method, nonholonomic rolling constraints) from the specification alone; its
model_coordinates maps a physical state to the generated model's coordinates (heading
psi, camber 0, spin phi_i, hub_i = phi_i - theta per wheel, then the contact points).
Measured (this machine): accelerations, contact forces and contact-point rates agree to
2.3e-14 relative at 20 random states per h; scenario A and C trajectories (runtime rtol
1e-10) to 2.6e-9 and 6.2e-10; scenario B's energy drift is 2.9e-12 relative over 1 s;
dE/dt equals the input power to 3e-15; the C runtime (RK4, 1 ms) matches the Python
runtime on scenario A to 1.8e-9. The asserts keep a margin over these figures.
"""

from __future__ import annotations

import csv
import json
import subprocess
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from soagen.codegen.build import BuiltModel, build_model
from soagen.model.parse import load_topology
from soagen.pipeline import generate
from soagen.runtime.model import load_model
from soagen.runtime.scenario import run
from soagen.runtime.scenario_file import load_scenario
from tests.checks import rel_err, spread, worst, worst_rel
from tests.conftest import EXAMPLES, GENERATED
from tests.peers import kane_cart
from tests.reference_checks import kane_cart_error

SCENARIOS = EXAMPLES / "scenarios"


@cache
def cart() -> BuiltModel:
    return build_model(load_topology(EXAMPLES / "two_wheeled_cart.yaml"))


def random_physical_state(rng: np.random.Generator) -> dict[str, float]:
    values = rng.uniform(-1.5, 1.5, len(kane_cart.STATE_NAMES))
    return dict(zip(kane_cart.STATE_NAMES, values.tolist(), strict=True))


def test_dof_from_the_rank_analysis() -> None:
    """3 independent DOF (two spins and the pitch), not the paper's 2 (docs say why)."""
    info = json.loads((GENERATED / "two_wheeled_cart" / "model.json").read_text())
    assert info["dof"] == {"total": 12, "joints": 8, "pseudo": 4, "dependent": 5,
                           "independent": 3}  # fmt: skip
    assert info["closure"]["rows"] == 10 and info["closure"]["rank"] == 9
    assert info["closure"]["redundant_rows"] == ["body.right.vy"]  # the lateral self-stress
    assert set(info["indeterminate"]) >= {"F_contact.left.lateral", "F_contact.right.lateral"}
    assert not any("normal" in n or "longitudinal" in n for n in info["indeterminate"])
    assert not any(n.startswith("F_contact_total") for n in info["indeterminate"])


@pytest.mark.parametrize("h", [0.2, 0.0, 0.35])
def test_matches_kane_at_random_states(h: float) -> None:
    """Accelerations, contact forces and contact-point rates at 20 random states.

    tests/reference_checks.kane_cart_error (also run on broken models by
    test_check_mutations.py); the individual lateral forces must be NaN (self-stress).
    """
    assert kane_cart_error(cart().functions, h, seed=int(100 * h)) < 1e-12  # seen 2.3e-14


def test_normal_forces_at_rest_upright() -> None:
    q, qd = kane_cart.model_coordinates(dict.fromkeys(kane_cart.STATE_NAMES, 0.0))
    per_wheel, total = (v.full() for v in cart().functions["contact_forces"](q, qd, [0, 0], [0.2]))
    np.testing.assert_allclose(per_wheel[2], [58.86, 58.86], rtol=1e-13)
    np.testing.assert_allclose(per_wheel[0], [0, 0], atol=1e-12)
    np.testing.assert_allclose(total.ravel(), [0, 0, 117.72], rtol=1e-13, atol=1e-12)


def test_contact_acceleration_is_not_zero() -> None:
    """A wheel spinning at s: its material contact point accelerates at r s^2 upward.

    known-traps.md: zeroing it changes the normal forces (63.51 N vs 32.49 N at one state).
    Checked through the tree: the wheel centre of a wheel rolling straight at constant spin
    has zero acceleration, so the ground must carry exactly the weight and the spin's
    centripetal term is absent from the normal force.
    """
    s = dict.fromkeys(kane_cart.STATE_NAMES, 0.0)
    s.update(phi1_d=4.0, phi2_d=4.0, theta_d=4.0)  # rolling straight, body spinning along
    q, qd = kane_cart.model_coordinates(s)
    ref = kane_cart.forward(0.0, s, (0.0, 0.0))
    per_wheel, _ = (v.full() for v in cart().functions["contact_forces"](q, qd, [0, 0], [0.0]))
    assert ref["N1"] == pytest.approx(58.86, rel=1e-12)
    np.testing.assert_allclose(per_wheel[2], [ref["N1"], ref["N2"]], rtol=1e-12)


def _scenario_run(name: str):  # type: ignore[no-untyped-def]
    model = load_model(GENERATED / "two_wheeled_cart")
    return model, run(model, load_scenario(SCENARIOS / f"two_wheeled_cart_{name}.yaml", model))


def _kane_initial(pitch: float) -> dict[str, float]:
    s = dict.fromkeys(kane_cart.STATE_NAMES, 0.0)
    s["theta"] = pitch
    return s


@pytest.mark.parametrize(
    ("name", "h", "pitch", "tau"),
    [
        ("A", 0.2, 0.1, lambda t: (0.5, 0.2)),
        ("C", 0.0, 0.0, lambda t: (np.sin(2 * t), np.cos(2 * t))),
    ],
)
def test_scenario_trajectories_match_kane(name: str, h: float, pitch: float, tau) -> None:  # type: ignore[no-untyped-def]
    model, result = _scenario_run(name)
    traj = result.trajectory
    assert result.moved_by == 0.0  # the scenario's start is consistent as written
    t = traj.t[:: max(1, len(traj.t) // 40)]
    ref = kane_cart.simulate(h, _kane_initial(pitch), tau, float(t[-1]), t)
    kin = model.functions["kinematics"]
    errors: list[float] = []
    for k, tk in enumerate(t):
        x = traj.x[np.searchsorted(traj.t, tk)]
        q, qd = x[:12], x[12:]
        p_body = kin(q=q, qd=qd, p=[h])["p_loads"].full().ravel()
        ours = [p_body[0], p_body[1], q[0], q[2] - q[3], q[2], q[6], qd[2], qd[6]]
        theirs = [ref[n][k] for n in ("x", "y", "psi", "theta", "phi1", "phi2")]
        theirs += [ref["phi1_d"][k], ref["phi2_d"][k]]
        errors.append(worst_rel(zip(ours, theirs, strict=True)))
    assert worst(errors) < 1e-8  # seen 2.6e-9 (A), 6.2e-10 (C) at runtime rtol 1e-10


def test_scenario_b_conserves_energy() -> None:
    model, result = _scenario_run("B")
    E = model.functions["energy"]
    energies = [float(sum(E(x[:12], x[12:], [0.2]))) for x in result.trajectory.x]
    drift = spread(energies) / abs(energies[0])
    assert drift < 1e-10  # seen 2.9e-12 (runtime rtol 1e-11, closure projection each step)
    pitch = result.trajectory.x[:, 2] - result.trajectory.x[:, 3]
    assert pitch.max() > 5.5  # the body swings under the axle (known-traps.md)


def test_energy_rate_equals_input_power_along_scenario_a() -> None:
    """dE/dt = (dE/dx) x_dot from the generated functions equals tau_i * qd_hub_i."""
    import casadi as ca

    model, result = _scenario_run("A")
    F = model.functions
    x = ca.SX.sym("x", 20)
    E = ca.sum1(ca.vertcat(*F["energy"](x[:12], x[12:], [0.2])))
    rate = ca.Function("rate", [x], [ca.jacobian(E, x) @ F["ode"](x, [0.5, 0.2], [0.2])])
    errors = []
    for xk in result.trajectory.x[::5]:
        power = 0.5 * xk[12 + 3] + 0.2 * xk[12 + 7]
        errors.append(rel_err(float(rate(xk)), power))
    assert worst(errors) < 1e-12  # seen 3e-15


def test_csv_has_every_named_output(tmp_path: Path) -> None:
    from soagen.runtime.outputs import write_outputs

    _, result = _scenario_run("A")
    csv_path, png = write_outputs(result, tmp_path)
    with open(csv_path, newline="") as fh:
        header = next(csv.reader(fh))
    for column in ("load0_x", "load0_y", "load0_yaw", "wheel_left_z", "wheel_right_pitch",
                   "wheel_left_spin_d", "left_normal",
                   "right_normal", "left_longitudinal", "left_lateral", "contact_total_y",
                   "T_pz_left", "T_py_left", "E_total", "wheel_left_heading_dd"):  # fmt: skip
        assert column in header
    assert png is not None and png.stat().st_size > 10_000


def test_c_runtime_matches_python_on_scenario_a(tmp_path: Path) -> None:
    folder = tmp_path / "cart"
    generate(EXAMPLES / "two_wheeled_cart.yaml", folder, target="c-runtime")
    subprocess.run(["make", "-s"], cwd=folder, check=True, capture_output=True)
    _, result = _scenario_run("A")
    x0 = " ".join(f"{v:.17g}" for v in result.trajectory.x[0])
    (folder / "run.txt").write_text(f"dt 0.001\nt_end 1.5\nevery 100\nx0 {x0}\nu 0.5 0.2\np 0.2\n")
    subprocess.run([str(folder / "simulate"), "run.txt", "out.csv"], cwd=folder, check=True)
    with open(folder / "out.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    data = np.array(rows[1:], dtype=float)
    assert data[-1, 0] == pytest.approx(1.5)
    difference = np.abs(data[-1, 1:] - result.trajectory.x[-1]).max()
    assert difference < 1e-6  # seen 1.8e-9 (RK4's own error at 1 ms)


def test_an_inconsistent_start_is_moved_onto_the_constraints(tmp_path: Path) -> None:
    """Contacts given 0.1 m too close together: the start moves by about 0.05 m, and says so."""
    model = load_model(GENERATED / "two_wheeled_cart")
    text = (
        (SCENARIOS / "two_wheeled_cart_A.yaml")
        .read_text()
        .replace(
            "left_contact_y: 0.3, right_contact_y: -0.3",
            "left_contact_y: 0.25, right_contact_y: -0.25",
        )
    )
    (tmp_path / "s.yaml").write_text(text)
    result = run(model, load_scenario(tmp_path / "s.yaml", model))
    assert 0.02 < result.moved_by < 0.1
    q0 = result.trajectory.x[0, :12]
    np.testing.assert_allclose(np.abs(model.functions["closure"](q0, [0.2])[0].full()), 0,
                               atol=1e-12)  # fmt: skip
    assert abs(q0[9] - q0[11]) == pytest.approx(2 * kane_cart.D, abs=1e-12)
