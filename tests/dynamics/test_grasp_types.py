"""Ball and revolute grasps (``Grasp.kind``) of soagen.reference.numeric_closure.

Each non-rigid grasp is checked against the same mechanism written with rigid grasps:

* ``ball``: the 3-RPS platform of examples/three_leg_platform.yaml has a spherical joint at
  the top of every leg and rigid grasps. ``THREE_LEG_BALL`` welds the spherical joints of
  legs b and c (``type: fixed``) and makes their grasps ``ball`` instead (leg a carries the
  platform: a first grasp is rigid). The ball links' rotational inertia, which rode on the
  platform, is added to the platform's; their mass sits at the ball centre, whose motion
  is the same either way. Same mechanism, so the common joints move identically.
* ``revolute``: examples/five_bar.yaml pins arm right to the (massless) pin body with a
  revolute joint ``pin`` and a rigid grasp; ``FIVE_BAR_REVOLUTE`` drops the ``pin`` link,
  moves its mass properties to the pin body and makes the grasp ``revolute`` about the
  grasp frame's z (= world z). The five-bar is planar: the projected angular rows of the
  revolute grasp vanish identically, so the spatial pair ``SPATIAL_RIGID`` (a 4R arm and a
  5R arm whose last joint turns about its tip's z, rigid grasps) / ``SPATIAL_REVOLUTE``
  (the 5R arm without its last link, whose mass properties go to the load, and a
  revolute grasp) checks them and their velocity-product terms.

States are made consistent on the rigid original (``project_consistent``) and mapped to
the modified mechanism by dropping the removed joints' coordinates. Pinocchio
(``tests.peers.pin_model.build_pin_closed_chain``) models a ball grasp as a
``CONTACT_3D`` constraint and a revolute grasp as two ``CONTACT_3D`` points on the hinge
axis. Reached: qdd of the common joints original vs modified ~1e-14 relative (asserted
1e-9), KKT vs Pinocchio ~1e-13 (asserted 1e-9).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from soagen.model.parse import load_topology, parse_topology
from soagen.model.topology import Topology
from soagen.reference.grasps import GRASP_ROWS
from soagen.reference.numeric_closure import ClosedChainNumeric
from tests.peers.pin_model import build_pin_closed_chain

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
RTOL = 1e-9

# --------------------------------------------------------------------------- topologies

THREE_LEG_BALL = """
name: three_leg_platform_ball
description: examples/three_leg_platform.yaml with the spherical joints of legs b and c
  replaced by ball grasps
independent: [a_upper, b_upper, c_upper]
parameters:
  m_platform: {value: 3.0, unit: kg}
arms:
  - name: leg_a
    base: {position: [0.400000, 0.000000, 0], rpy: [0, 0, 0.000000]}
    links:
      - {name: a_lower, joint: {type: revolute, axis: [0, 1, 0]}, rpy: [0, -0.380506, 0],
         mass: 1.0, com: [0, 0, 0.15], inertia: {ixx: 0.008, iyy: 0.008, izz: 0.0005}}
      - {name: a_upper, joint: {type: prismatic, axis: [0, 0, 1], actuated: true, damping: 5},
         mass: 0.5, com: [0, 0, 0.35], inertia: {ixx: 0.003, iyy: 0.003, izz: 0.0002}}
      - {name: a_ball, joint: {type: spherical, sequence: zxy}, offset: [0, 0, 0.538516],
         mass: 0.1, inertia: {ixx: 0.00005, iyy: 0.00005, izz: 0.00005}}
  - name: leg_b
    base: {position: [-0.200000, 0.346410, 0], rpy: [0, 0, 2.094395]}
    links:
      - {name: b_lower, joint: {type: revolute, axis: [0, 1, 0]}, rpy: [0, -0.380506, 0],
         mass: 1.0, com: [0, 0, 0.15], inertia: {ixx: 0.008, iyy: 0.008, izz: 0.0005}}
      - {name: b_upper, joint: {type: prismatic, axis: [0, 0, 1], actuated: true, damping: 5},
         mass: 0.5, com: [0, 0, 0.35], inertia: {ixx: 0.003, iyy: 0.003, izz: 0.0002}}
      - {name: b_ball, joint: {type: fixed}, offset: [0, 0, 0.538516], mass: 0.1}
  - name: leg_c
    base: {position: [-0.200000, -0.346410, 0], rpy: [0, 0, 4.188790]}
    links:
      - {name: c_lower, joint: {type: revolute, axis: [0, 1, 0]}, rpy: [0, -0.380506, 0],
         mass: 1.0, com: [0, 0, 0.15], inertia: {ixx: 0.008, iyy: 0.008, izz: 0.0005}}
      - {name: c_upper, joint: {type: prismatic, axis: [0, 0, 1], actuated: true, damping: 5},
         mass: 0.5, com: [0, 0, 0.35], inertia: {ixx: 0.003, iyy: 0.003, izz: 0.0002}}
      - {name: c_ball, joint: {type: fixed}, offset: [0, 0, 0.538516], mass: 0.1}
loads:
  - name: platform
    mass: m_platform
    inertia: {ixx: 0.0301, iyy: 0.0301, izz: 0.0601}   # + the b and c ball links' 5e-5
    grasps:
      - {arm: leg_a, position: [0.200000, 0.000000, 0], rpy: [0, -0.380506, 0.000000]}
      - {arm: leg_b, type: ball, position: [-0.100000, 0.173205, 0]}
      - {arm: leg_c, type: ball, position: [-0.100000, -0.173205, 0], rpy: [0.3, 0.2, 0.1]}
"""
# (the rpy of a ball grasp does not matter: only its point is constrained)

FIVE_BAR_REVOLUTE = """
name: five_bar_revolute
description: examples/five_bar.yaml with the pin joint replaced by a revolute grasp
gravity: [0, -9.81, 0]
arms:
  - name: left
    base: {rpy: [0, 0, 1.836876]}
    links:
      - {name: left_upper, joint: {type: revolute, axis: [0, 0, 1], actuated: true},
         mass: 0.6, com: [0.15, 0, 0], inertia: {ixx: 0.0001, iyy: 0.0045, izz: 0.0045}}
      - {name: left_lower, joint: {type: revolute, axis: [0, 0, 1]}, offset: [0.3, 0, 0],
         rpy: [0, 0, -1.459455],
         mass: 0.4, com: [0.15, 0, 0], inertia: {ixx: 0.0001, iyy: 0.003, izz: 0.003}}
    tip: {position: [0.3, 0, 0]}
  - name: right
    base: {position: [0.4, 0, 0], rpy: [0, 0, 1.304716]}
    links:
      - {name: right_upper, joint: {type: revolute, axis: [0, 0, 1], actuated: true},
         mass: 0.6, com: [0.15, 0, 0], inertia: {ixx: 0.0001, iyy: 0.0045, izz: 0.0045}}
      - {name: right_lower, joint: {type: revolute, axis: [0, 0, 1]}, offset: [0.3, 0, 0],
         rpy: [0, 0, 1.459455],
         mass: 0.4, com: [0.15, 0, 0], inertia: {ixx: 0.0001, iyy: 0.003, izz: 0.003}}
    tip: {position: [0.3, 0, 0]}
loads:
  - name: pin_body
    mass: 0.05                                              # the pin link's
    inertia: {ixx: 0.00001, iyy: 0.00001, izz: 0.00001}
    grasps:
      - {arm: left}
      - {arm: right, type: revolute}    # hinge axis: z of the grasp frame = world z
"""
PIN_MASS = 0.05

_SPATIAL_HEAD = """
name: {name}
gravity: [0, 0, -9.81]
parameters:
  d: {{value: 0.1, unit: N m s/rad}}
arms:
  - name: left
    links:
      - {{name: l1, joint: {{type: revolute, axis: [0, 0, 1], actuated: true, damping: d}},
         offset: [0, 0, 0.1], mass: 2.0, com: [0, 0, 0.05],
         inertia: {{ixx: 0.01, iyy: 0.01, izz: 0.005}}}}
      - {{name: l2, joint: {{type: revolute, axis: [0, 1, 0], actuated: true, damping: d,
         stiffness: 4.0}}, offset: [0, 0, 0.2], mass: 1.5, com: [0.01, 0, 0.15],
         inertia: {{ixx: 0.015, iyy: 0.015, izz: 0.003, ixz: 0.001}}}}
      - {{name: l3, joint: {{type: revolute, axis: [0, 1, 0], actuated: true, damping: d}},
         offset: [0.02, 0, 0.35], mass: 1.0, com: [0, 0.01, 0.12],
         inertia: {{ixx: 0.008, iyy: 0.008, izz: 0.002}}}}
      - {{name: l4, joint: {{type: revolute, axis: [1, 0, 0], actuated: true, damping: d}},
         offset: [0, 0, 0.3], mass: 0.5, com: [0, 0, 0.04],
         inertia: {{ixx: 0.001, iyy: 0.001, izz: 0.0006}}}}
    tip: {{position: [0, 0, 0.1]}}
  - name: right
    base: {{position: [0.7, 0.05, 0], rpy: [0, 0, 3.0]}}
    links:
      - {{name: r1, joint: {{type: revolute, axis: [0, 0, 1], actuated: true, damping: d}},
         offset: [0, 0, 0.1], mass: 2.0, com: [0, 0, 0.05],
         inertia: {{ixx: 0.01, iyy: 0.01, izz: 0.005}}}}
      - {{name: r2, joint: {{type: revolute, axis: [0, 1, 0], actuated: true, damping: d}},
         offset: [0, 0, 0.2], mass: 1.5, com: [0.01, 0, 0.15],
         inertia: {{ixx: 0.015, iyy: 0.015, izz: 0.003, ixz: 0.001}}}}
      - {{name: r3, joint: {{type: revolute, axis: [0, 1, 0], actuated: true, damping: d}},
         offset: [0.02, 0, 0.35], mass: 1.0, com: [0, 0.01, 0.12],
         inertia: {{ixx: 0.008, iyy: 0.008, izz: 0.002}}}}
      - {{name: r4, joint: {{type: revolute, axis: [1, 0, 0], actuated: true, damping: d}},
         offset: [0, 0, 0.3], mass: 0.5, com: [0, 0, 0.04],
         inertia: {{ixx: 0.001, iyy: 0.001, izz: 0.0006}}}}"""
_SPATIAL_LAST = """
      - {{name: r5, joint: {{type: revolute, axis: [0, 0, 1]}}, offset: {offset},
         mass: {mass}, com: {com}, inertia: {{ixx: {i[0][0]!r}, iyy: {i[1][1]!r},
         izz: {i[2][2]!r}, ixy: {i[0][1]!r}, ixz: {i[0][2]!r}, iyz: {i[1][2]!r}}}}}
    tip: {{position: {tip}}}"""
_SPATIAL_TIP_ONLY = """
    tip: {{position: {tip}}}"""
_SPATIAL_LOAD = """
loads:
  - name: box
    mass: {mass!r}
    com: {com}
    inertia: {{ixx: {i[0][0]!r}, iyy: {i[1][1]!r}, izz: {i[2][2]!r}, ixy: {i[0][1]!r},
               ixz: {i[0][2]!r}, iyz: {i[1][2]!r}}}
    grasps:
      - {{arm: left, position: [-0.1, 0, 0], rpy: [0, 1.2, 0.3]}}
      - {{arm: right, type: {kind}, position: {position}, rpy: {rpy}}}
"""
# the right arm's last link r5 (turning about its tip's z axis) and the box
R5_OFFSET, R5_TIP = np.array([0.0, 0.0, 0.05]), np.array([0.0, 0.0, 0.08])
R5_MASS, R5_COM = 0.3, np.array([0.01, 0.005, 0.02])
R5_INERTIA = np.array([[4e-4, 2e-5, 1e-5], [2e-5, 3e-4, -3e-5], [1e-5, -3e-5, 2e-4]])
BOX_MASS, BOX_COM = 1.2, np.array([0.02, 0.0, 0.01])
BOX_INERTIA = np.array([[0.004, 1e-4, 0.0], [1e-4, 0.006, 0.0], [0.0, 0.0, 0.008]])
SPATIAL_Q0 = np.array([0.3, 0.5, 0.8, 0.2, -0.2, 0.6, 0.7, -0.3, 0.4])
"""The configuration at which the rigid spatial chain is closed (sets grasp 2's placement)."""


def _vec(v: np.ndarray) -> str:
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def _mat(m: np.ndarray) -> list[list[float]]:
    return [[float(x) for x in row] for row in m]


def _combined(
    bodies: list[tuple[float, np.ndarray, np.ndarray]],
) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, COM and inertia about the COM of rigidly joined ``(mass, com, inertia)``."""
    mass = sum(m for m, _, _ in bodies)
    com = sum(m * c for m, c, _ in bodies) / mass
    inertia = sum(
        i + m * (float((c - com) @ (c - com)) * np.eye(3) - np.outer(c - com, c - com))
        for m, c, i in bodies
    )
    return mass, com, inertia


def _spatial_yaml(kind: str, grasp_rotation: np.ndarray, grasp_position: np.ndarray) -> str:
    """The spatial chain: ``rigid`` (with r5) or ``revolute`` (r5 moved into the box)."""
    rpy = _vec(pin.rpy.matrixToRpy(grasp_rotation))
    if kind == "rigid":
        arm_end = _SPATIAL_LAST.format(
            offset=_vec(R5_OFFSET), mass=R5_MASS, com=_vec(R5_COM), i=_mat(R5_INERTIA),
            tip=_vec(R5_TIP),
        )  # fmt: skip
        mass, com, inertia = BOX_MASS, BOX_COM, BOX_INERTIA
    else:
        arm_end = _SPATIAL_TIP_ONLY.format(tip=_vec(R5_OFFSET + R5_TIP))
        # r5's frame is the tip frame moved back by R5_TIP along its z (the tip has no rpy)
        r5_origin = grasp_position - grasp_rotation @ R5_TIP
        mass, com, inertia = _combined([
            (BOX_MASS, BOX_COM, BOX_INERTIA),
            (R5_MASS, r5_origin + grasp_rotation @ R5_COM,
             grasp_rotation @ R5_INERTIA @ grasp_rotation.T),
        ])  # fmt: skip
    return (
        _SPATIAL_HEAD.format(name=f"spatial_{kind}")
        + arm_end
        + _SPATIAL_LOAD.format(
            mass=mass, com=_vec(com), i=_mat(inertia), kind=kind,
            position=_vec(grasp_position), rpy=rpy,
        )
    )  # fmt: skip


@functools.cache
def _spatial_pair() -> tuple[str, str]:
    """(rigid, revolute) YAML, grasp 2 placed so that the rigid chain closes at SPATIAL_Q0."""
    draft = parse_topology(_spatial_yaml("rigid", np.eye(3), np.zeros(3)), "<draft>")
    (r_wl, p_wl), (r_t2, p_t2) = (
        ClosedChainNumeric(draft).load_poses(SPATIAL_Q0)[0],
        ClosedChainNumeric(draft).tree.tip_poses(SPATIAL_Q0)[1],
    )
    rotation, position = r_wl.T @ r_t2, r_wl.T @ (p_t2 - p_wl)
    rotation = pin.rpy.rpyToMatrix(pin.rpy.matrixToRpy(rotation))  # exactly an rpy matrix
    return _spatial_yaml("rigid", rotation, position), _spatial_yaml("revolute", rotation, position)


# --------------------------------------------------------------------------- the pairs


@dataclasses.dataclass(frozen=True)
class Pair:
    """A rigid-grasp original and the same mechanism with ball / revolute grasps."""

    original: Topology
    modified: Topology
    q0: np.ndarray  # a configuration of the original near a closed, non-singular pose
    rank: int  # rank of the original's load-eliminated velocity constraint

    @functools.cached_property
    def chains(self) -> tuple[ClosedChainNumeric, ClosedChainNumeric]:
        return ClosedChainNumeric(self.original), ClosedChainNumeric(self.modified)

    @functools.cached_property
    def common(self) -> list[int]:
        """Indices into the original's q of the modified's coordinates (same names)."""
        names = self.original.state_names
        return [names.index(n) for n in self.modified.state_names]

    def states(self, seed: int, count: int = 5) -> list[tuple[np.ndarray, ...]]:
        """Consistent ``(q, qd, tau)`` of the original and ``(q, qd)`` mapped to the modified."""
        original, _ = self.chains
        rng, out = np.random.default_rng(seed), []
        while len(out) < count:
            q, qd = original.project_consistent(
                self.q0 + rng.uniform(-0.2, 0.2, original.nv), rng.normal(size=original.nv)
            )
            sv = np.linalg.svd(original.velocity_constraint(q), compute_uv=False)
            if sv[self.rank - 1] < 0.05 * sv[0]:  # near a singular configuration
                continue
            tau = rng.normal(size=len(self.original.input_names))
            out.append((q, qd, tau, q[self.common], qd[self.common]))
        return out


@functools.cache
def pair(name: str) -> Pair:
    if name == "three_leg_ball":
        return Pair(
            load_topology(EXAMPLES / "three_leg_platform.yaml"),
            parse_topology(THREE_LEG_BALL, "<three_leg_ball>"),
            np.zeros(15),
            12,
        )
    if name == "five_bar_revolute":
        return Pair(
            load_topology(EXAMPLES / "five_bar.yaml"),
            parse_topology(FIVE_BAR_REVOLUTE, "<five_bar_revolute>"),
            np.zeros(5),
            3,
        )
    rigid, revolute = _spatial_pair()
    return Pair(
        parse_topology(rigid, "<spatial_rigid>"),
        parse_topology(revolute, "<spatial_revolute>"),
        SPATIAL_Q0,
        6,
    )


PAIRS = ["three_leg_ball", "five_bar_revolute", "spatial_revolute"]


def rel_close(actual: object, expected: object, rtol: float = RTOL, what: str = "") -> None:
    expected = np.asarray(expected, dtype=float)
    scale = max(1.0, float(np.abs(expected).max(initial=0.0)))
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale, err_msg=what)


# --------------------------------------------------------------------------- model data


def test_grasp_types_give_their_row_counts() -> None:
    kinds = {
        name: [g.kind for load in pair(name).modified.loads for g in load.grasps] for name in PAIRS
    }
    assert kinds == {
        "three_leg_ball": ["rigid", "ball", "ball"],
        "five_bar_revolute": ["rigid", "revolute"],
        "spatial_revolute": ["rigid", "revolute"],
    }
    for name in PAIRS:
        chain = pair(name).chains[1]
        rows = [GRASP_ROWS[k] for k in kinds[name]]
        assert chain.n_constraints == sum(rows)
        assert chain.n_closure == sum(rows[1:])
        assert [s.stop - s.start for s in chain.grasp_rows] == rows
        assert [s.stop - s.start for s in chain.closure_rows] == [0, *rows[1:]]
        q = pair(name).states(0, count=1)[0][3]
        assert chain.constraint_jacobian(q).shape == (sum(rows), chain.nv + 6)
        selection = chain.constraint_selection(q)
        np.testing.assert_allclose(selection @ selection.T, np.eye(sum(rows)), atol=1e-15)


def test_first_grasp_must_be_rigid() -> None:
    topology = pair("five_bar_revolute").modified
    load = topology.loads[0]
    swapped = dataclasses.replace(load, grasps=load.grasps[::-1])
    with pytest.raises(ValueError, match="first grasp must be rigid"):
        ClosedChainNumeric(dataclasses.replace(topology, loads=(swapped,)))


# --------------------------------------------------------------------------- same mechanism


@pytest.mark.parametrize("name", PAIRS)
def test_same_mechanism_same_motion(name: str) -> None:
    """Original (joints + rigid grasps) vs modified (ball / revolute grasps), same states."""
    p = pair(name)
    original, modified = p.chains
    for q, qd, tau, q_m, qd_m in p.states(seed=PAIRS.index(name)):
        # the mapped state is consistent for the modified mechanism
        assert np.abs(modified.closure_residual(q_m)).max() < 1e-12
        assert np.abs(modified.velocity_constraint(q_m) @ qd_m).max() < 1e-12
        v_c = modified.load_velocities(q_m, qd_m).reshape(-1)
        g = modified.constraint_jacobian(q_m)
        assert np.abs(g @ np.concatenate([qd_m, v_c])).max() < 1e-12
        qdd, alpha, _ = original.forward_dynamics(q, qd, tau)
        qdd_m, alpha_m, wrenches = modified.forward_dynamics(q_m, qd_m, tau)
        rel_close(qdd_m, qdd[p.common], what="qdd of the common joints")
        # the load frame rides on the (unchanged) first arm: the same load motion, up to
        # the COM moved by the revolute pair's extra mass
        rel_close(alpha_m[:, :3], alpha[:, :3], what="load angular acceleration")
        qdd_w, alpha_w, welded = modified.forward_dynamics_welded(q_m, qd_m, tau)
        rel_close(qdd_w, qdd_m, what="qdd welded vs free")
        rel_close(alpha_w, alpha_m, what="load acceleration welded vs free")
        scale = max(1.0, float(np.abs(modified.constraint_bias(q_m, qd_m)).max()))
        residual = modified.acceleration_residual(q_m, qd_m, qdd_m, alpha_m)
        assert np.abs(residual).max() < 1e-12 * scale
        # the arm equations M qdd + C + J^T F_t = T hold with the 6-vector grasp wrenches
        tips = np.zeros((len(p.modified.arms), 6))
        for grasp, w in zip(modified.grasps, wrenches, strict=True):
            tips[grasp.arm] = w
        rel_close(
            modified.tree.inverse_dynamics(q_m, qd_m, qdd_m, tips),
            modified.tree.joint_forces(q_m, qd_m, tau),
            what="arm equations with the grasp wrenches",
        )
        # ... and G^T lambda is the same for both multiplier conventions
        g_6 = modified.constraint_selection(q_m).T @ g
        rel_close(g_6.T @ welded.reshape(-1), g_6.T @ wrenches.reshape(-1), what="G^T lambda")


@pytest.mark.parametrize("name", PAIRS)
def test_wrenches_have_the_grasp_type(name: str) -> None:
    """Ball: a pure force. Revolute: no torque about the hinge axis (grasp frame z)."""
    p = pair(name)
    _, modified = p.chains
    for _, _, tau, q, qd in p.states(seed=10 + PAIRS.index(name), count=3):
        r_wl = modified.load_poses(q)[0][0]
        for wrenches in (modified.forward_dynamics(q, qd, tau)[2],
                         modified.forward_dynamics_welded(q, qd, tau)[2]):  # fmt: skip
            scale = float(np.abs(wrenches).max())
            for grasp, w in zip(modified.grasps, wrenches, strict=True):
                if grasp.kind == "ball":
                    assert np.abs(w[:3]).max() <= 1e-14 * scale
                elif grasp.kind == "revolute":
                    axis = r_wl @ grasp.rotation[:, 2]
                    assert abs(axis @ w[:3]) <= 1e-14 * scale
        stresses = modified.self_stresses(q)
        g_6 = modified.constraint_selection(q).T @ modified.constraint_jacobian(q)
        assert np.abs(g_6.T @ stresses).max(initial=0.0) < 1e-12


def test_five_bar_revolute_grasp_force_is_the_pin_joint_force() -> None:
    """The revolute grasp transmits what the pin joint did.

    That is the pin link's grasp force plus its inertia and weight,
    ``F = F_grasp,original + m (a - g)`` (the in-plane rows, which are determinate).
    """
    p = pair("five_bar_revolute")
    original, modified = p.chains
    gravity = modified.tree.gravity
    for q, qd, tau, q_m, qd_m in p.states(seed=20, count=3):
        _, _, w_orig = original.forward_dynamics(q, qd, tau)
        _, alpha, w_mod = modified.forward_dynamics(q_m, qd_m, tau)
        expected = w_orig[1, 3:] + PIN_MASS * (alpha[0, 3:] - gravity)  # pin at the COM
        rel_close(w_mod[1, 3:5], expected[:2], what="in-plane grasp force")
        assert abs(w_mod[1, 2]) < 1e-12  # no torque about the hinge


# --------------------------------------------------------------------------- Pinocchio


@pytest.mark.parametrize("name", PAIRS)
def test_matches_pinocchio(name: str) -> None:
    """Ball: CONTACT_3D; revolute: two CONTACT_3D points on the axis (one redundant row)."""
    p = pair(name)
    _, modified = p.chains
    ref = build_pin_closed_chain(p.modified)
    redundant = name != "three_leg_ball"  # the two-point revolute (and the planar five-bar)
    for _, _, tau, q, qd in p.states(seed=30 + PAIRS.index(name), count=3):
        qdd_ref, wrench_ref = ref.forward_dynamics(
            q, qd, tau, mu=1e-2 if redundant else 0.0, max_iter=200 if redundant else 1
        )
        qdd, _, welded = modified.forward_dynamics_welded(q, qd, tau)
        rel_close(qdd, qdd_ref, what="qdd vs Pinocchio")
        if name == "five_bar_revolute":  # planar: only n_z, f_x, f_y are determinate
            rel_close(welded[1:, 2:5], wrench_ref[:, 2:5], what="in-plane wrench")
        else:
            rel_close(welded[1:], wrench_ref, what="grasp wrenches vs Pinocchio")
            # full rank: unique multipliers, the free-load ones are the same
            rel_close(modified.forward_dynamics(q, qd, tau)[2], welded, what="free vs welded")


# --------------------------------------------------------------------------- closure


@pytest.mark.parametrize("name", PAIRS)
def test_closure_jacobian_and_projection(name: str) -> None:
    """Exact closure Jacobian (central differences) and Newton from a perturbed pose."""
    p = pair(name)
    _, modified = p.chains
    rng = np.random.default_rng(40 + PAIRS.index(name))
    for _, _, _, q, _ in p.states(seed=40 + PAIRS.index(name), count=2):
        q_off = q + rng.uniform(-0.05, 0.05, modified.nv)  # off the manifold
        jac, h = modified.closure_jacobian(q_off), 1e-6
        numeric = np.column_stack([
            (modified.closure_residual(q_off + h * e) - modified.closure_residual(q_off - h * e))
            / (2 * h)
            for e in np.eye(modified.nv)
        ])  # fmt: skip
        np.testing.assert_allclose(jac, numeric, atol=1e-8)
        # on the manifold its null space is that of the velocity constraint
        a_mat, d_res = modified.velocity_constraint(q), modified.closure_jacobian(q)
        basis = np.linalg.svd(a_mat)[2][np.linalg.matrix_rank(a_mat, 1e-10) :].T
        assert np.abs(d_res @ basis).max(initial=0.0) < 1e-12
        q_new, qd_new = modified.project_consistent(q_off, rng.normal(size=modified.nv))
        assert np.abs(modified.closure_residual(q_new)).max() <= 1e-13
        assert np.abs(modified.velocity_constraint(q_new) @ qd_new).max() < 1e-12
        assert np.abs(q_new - q_off).max() < 0.2 * math.pi


def test_revolute_residual_sees_axis_misalignment() -> None:
    """Turning the tip about an axis normal to the hinge shows in the angular rows only."""
    p = pair("spatial_revolute")
    original, modified = p.chains
    q, *_ = p.states(seed=50, count=1)[0]
    q_m = q[p.common].copy()
    res = modified.closure_residual(q_m)
    assert np.abs(res).max() < 1e-12
    q_m[-1] += 1e-3  # r4 turns about x, normal to the hinge z
    res = modified.closure_residual(q_m)
    assert np.abs(res[:2]).max() > 1e-4  # [b_x . z_tip, b_y . z_tip]
    # first order in the 1e-3 turn; reached 1.7e-7 relative (the h^2/6 of sin h)
    np.testing.assert_allclose(res[:2], modified.closure_jacobian(q[p.common])[:2, -1] * 1e-3,
                               rtol=1e-6)  # fmt: skip
    # r5 turning about the hinge breaks the original's rigid grasp (its rotation rows)
    q_rot = q.copy()
    q_rot[-1] += 0.5
    assert np.abs(original.closure_residual(q_rot)[:3]).max() > 0.4
