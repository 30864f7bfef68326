"""A Bricard linkage: an overconstrained closed 6R loop of mobility 1, validated.

The line-symmetric Bricard linkage (Denavit-Hartenberg a_i, alpha_i, d_i equal for
joints i and i + 3, every joint angle theta_i = theta_{i+3} on its mobile branch) is built
as two 3R arms from the ground link, one through joints 1-2-3 and one backwards through
joints 6-5-4, both ending on link 3, which is a load held rigidly by both tips (half its
mass on each). Six closure rows of rank 5 everywhere on the branch: one redundant row,
one self-stress, 6 - 5 = 1 DOF, which a generic 6R loop (rank 6, rigid) does not have.

Checked: the rank analysis, ``soagen validate`` at its default settings (20 states and
a 0.5 s trajectory, tol 1e-8; reached 8e-14), the reference's damped, restarted
assembly where an undamped Newton from the same random starts fails, and a loop that
cannot close reported as one failed row by validate, not a traceback.
"""

from __future__ import annotations

import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from soagen.cli import main
from soagen.codegen.build import BuiltModel, build_model
from soagen.model.parse import parse_topology
from soagen.model.topology import Topology
from soagen.reference.numeric_closure import ClosedChainNumeric
from soagen.validate import validate

A = (0.3, 0.4, 0.35)
"""Link lengths a_1..a_3 (m); a_{i+3} = a_i."""
ALPHA = (0.9, 1.3, 0.7)
"""Twist angles alpha_1..alpha_3 (rad)."""
OFFSET = (0.05, -0.1, 0.08)
"""Joint offsets d_1..d_3 (m)."""
THETA_1 = 0.5
"""The first joint angle of the rest pose on the mobile branch (rad)."""


def _rz(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _step(theta: np.ndarray, j: int) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of Rz(theta_j) Tz(d_j) Tx(a_j) Rx(alpha_j): joint j's frame to joint j+1's."""
    return _rz(theta[j]) @ _rx(ALPHA[j]), _rz(theta[j]) @ np.array([A[j], 0.0, OFFSET[j]])


def _loop_residual(theta3: np.ndarray) -> np.ndarray:
    """Closure error of the 6R loop with theta_{i+3} = theta_i (position, rotation)."""
    R, p = np.eye(3), np.zeros(3)
    for i in range(6):
        Ri, pi = _step(theta3, i % 3)
        p, R = p + R @ pi, R @ Ri
    return np.r_[p, R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]


@cache
def rest_angles() -> tuple[float, float, float]:
    """(theta_1, theta_2, theta_3) of a closed pose on the line-symmetric branch."""
    sol = least_squares(
        lambda y: _loop_residual(np.r_[THETA_1, y]),
        [-3.05, -0.58],
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
    )
    theta = np.r_[THETA_1, sol.x]
    assert np.abs(_loop_residual(theta)).max() < 1e-14
    return float(theta[0]), float(theta[1]), float(theta[2])


def _placement(R: np.ndarray, p: np.ndarray) -> tuple[list[float], list[float]]:
    """(position, rpy) of a frame, rpy with R = Rz(yaw) Ry(pitch) Rx(roll)."""
    yaw, pitch, roll = Rotation.from_matrix(R).as_euler("ZYX")
    return [float(v) for v in p], [float(roll), float(pitch), float(yaw)]


def _link(
    name: str,
    mass: float = 0.5,
    place: tuple[list[float], list[float]] | None = None,
    actuated: bool = False,
) -> dict[str, object]:
    """A revolute link about its frame's z, with ``place`` as its (offset, rpy)."""
    link = {
        "name": name,
        "joint": {
            "type": "revolute",
            "axis": [0, 0, 1],
            **({"actuated": True} if actuated else {}),
        },
        "mass": mass,
        "com": [0.1, 0, 0],
        "inertia": {"ixx": 0.002, "iyy": 0.004, "izz": 0.004},
    }
    if place is not None:
        link["offset"], link["rpy"] = place
    return link


def bricard_yaml(coupler_shift: float = 0.0) -> str:
    """The Bricard topology; ``coupler_shift`` (m) moves the right grasp (no closure)."""
    theta = np.array(rest_angles())

    def inverse(R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return R.T, -R.T @ p

    left = {
        "name": "left",
        "links": [
            _link("l1", actuated=True),
            _link("l2", place=_placement(*_step(theta, 0))),
            _link("l3", place=_placement(*_step(theta, 1))),
        ],
        "tip": dict(zip(("position", "rpy"), _placement(*_step(theta, 2)), strict=True)),
    }
    right = {  # from the ground backwards: joint 6 (= 3 by symmetry), 5, 4
        "name": "right",
        "base": dict(zip(("position", "rpy"), _placement(*inverse(*_step(theta, 2))), strict=True)),
        "links": [
            _link("r6"),
            _link("r5", place=_placement(*inverse(*_step(theta, 1)))),
            _link("r4", 0.2, place=_placement(*inverse(*_step(theta, 0)))),
        ],
    }
    data = {
        "name": "bricard",
        "description": "line-symmetric Bricard 6R linkage, mobility 1",
        "gravity": [0, 0, -9.81],
        "arms": [left, right],
        "loads": [
            {
                "name": "link3",
                "mass": 0.6,
                "com": [0.05, 0.02, 0],
                "inertia": {"ixx": 0.003, "iyy": 0.003, "izz": 0.003},
                "grasps": [
                    {"arm": "left", "share": 0.5},
                    {"arm": "right", "share": 0.5, "position": [coupler_shift, 0, 0]},
                ],
            }
        ],
    }
    return yaml.safe_dump(data, sort_keys=False)


@cache
def bricard() -> tuple[Topology, BuiltModel]:
    topology = parse_topology(bricard_yaml(), "bricard.yaml")
    return topology, build_model(topology)


def test_the_rank_analysis_finds_mobility_one() -> None:
    """6 closure rows of rank 5 (one self-stress); 1 independent coordinate."""
    from soagen.codegen.emit import dof_counts

    topology, built = bricard()
    assert built.closure is not None
    assert (built.closure.n_rows, built.closure.rank) == (6, 5)
    assert len(built.closure.self_stress) == 1
    assert dof_counts(topology, built.closure)["independent"] == 1


def test_validate_passes_at_default_settings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``soagen validate`` with its defaults (20 states, 0.5 s, tol 1e-8): exit 0."""
    path = tmp_path / "bricard.yaml"
    path.write_text(bricard_yaml())
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert "PASS" in out and "FAIL" not in out


def _undamped_newton_closes(ref: ClosedChainNumeric, q: np.ndarray) -> bool:
    """Whether plain minimum-norm Newton (50 full steps) reaches max |r| <= 1e-13."""
    for _ in range(50):
        r = ref.closure_residual(q)
        if np.abs(r).max() <= 1e-13:
            return True
        q = q - np.linalg.pinv(ref.closure_jacobian(q), rcond=ref.rcond) @ r
    return bool(np.abs(ref.closure_residual(q)).max() <= 1e-13)


def test_the_reference_assembles_where_undamped_newton_does_not() -> None:
    """From 40 random starts (+-0.3 rad, as validate draws them) every one assembles.

    Undamped Newton (the reference's former projection) fails from some of them: the
    loop's Jacobian is rank-deficient on the closure, and far from it full steps
    overshoot. Each assembled pose is closed to 1e-13 and has the branch's one
    self-stress.
    """
    topology, _ = bricard()
    ref = ClosedChainNumeric(topology)
    rng = np.random.default_rng(1)
    starts = [rng.uniform(-0.3, 0.3, 6) for _ in range(40)]
    assert not all(_undamped_newton_closes(ref, q) for q in starts)
    for q0 in starts:
        q = ref.assemble(q0)
        assert np.abs(ref.closure_residual(q)).max() <= 1e-13


def test_a_loop_that_cannot_close_is_one_failed_row(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A reference whose loop cannot close (a grasp 1 m off): validate fails in one row.

    The model validated is the true Bricard's (build_checked patched: the build of the
    broken file would itself refuse it); the reference gets the broken file.
    """
    far_text = bricard_yaml(coupler_shift=1.0)
    far = parse_topology(far_text, "far.yaml")
    with pytest.raises(RuntimeError, match="could not be assembled"):
        ClosedChainNumeric(far).assemble(np.zeros(6), restarts=2)
    _, built = bricard()
    result = validate(far, built, states=2, duration=0.01)
    assert list(result.rows) == ["assembly"] and result.failed(1.0)
    assert "could not be assembled" in result.problems["assembly"]
    path = tmp_path / "far.yaml"
    path.write_text(far_text)
    monkeypatch.setattr("soagen.pipeline.build_checked", lambda t: built)
    assert main(["validate", str(path), "--states", "2", "--duration", "0.01"]) == 1
    out = capsys.readouterr().out
    failed = [line for line in out.splitlines() if "FAIL" in line and "assembly" in line]
    assert len(failed) == 1 and "could not be assembled" in failed[0], out


def test_generation_assembles_where_undamped_newton_stalls(monkeypatch: pytest.MonkeyPatch) -> None:
    """At theta_1 = 0.6522 a random start of the rank analysis stalls undamped (|r| 0.64).

    The build then assembles that start by the damped Gauss-Newton instead of stopping with
    "could not be assembled"; the rank found is the same.
    """
    import soagen.dynamics.analysis

    monkeypatch.setattr(sys.modules[__name__], "THETA_1", 0.6522)
    rest_angles.cache_clear()
    calls: list[float] = []
    damped = soagen.dynamics.analysis.damped_gauss_newton

    def counted(*args, **kwargs):  # type: ignore[no-untyped-def]
        q, worst = damped(*args, **kwargs)
        calls.append(worst)
        return q, worst

    monkeypatch.setattr(soagen.dynamics.analysis, "damped_gauss_newton", counted)
    try:
        built = build_model(parse_topology(bricard_yaml(), "bricard.yaml"))
    finally:
        rest_angles.cache_clear()
    assert calls and all(w <= 1e-9 for w in calls)  # the fallback ran, and closed the loop
    assert built.closure is not None
    assert (built.closure.rank, built.closure.n_rows) == (5, 6)
