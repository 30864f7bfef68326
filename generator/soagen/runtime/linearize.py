"""Linearisation of a generated model about a state, in its independent coordinates.

The state-space model ``ode_ind`` (paper 001 eq. 43) has the state x_ind = [q; qd_ind]:
all positions q (joints and rolling contacts) but only the independent velocities. About a
consistent state (an equilibrium, or a steady motion such as straight rolling), a
perturbation that stays on the closure moves the joints by delta_q = N delta_q_ind
(``velocity_map``: the closure's tangent map) with the rolling contacts' ground
coordinates held where they are. That leaves out one coupling: a perturbed wheel spin
moves its contact point, which changes the closure's geometry (and, on a terrain, the
ground under it); it matters for the slow rolling motions, not for the suspension,
body and wheel-hop modes. So

    d/dt [dq_ind; dqd_ind] = A [dq_ind; dqd_ind] + B du,
    A = [[0, I], [d(qdd_ind)/dq N, d(qdd_ind)/d(qd_ind)]],   B = [[0], [d(qdd_ind)/du]],

with the derivatives taken by CasADi from the generated function (no finite differences).
Its eigenvalues are the modes: lambda = -zeta omega +- i omega sqrt(1 - zeta^2).
Only the CasADi Functions of a model folder are used (soagen.runtime.model.load_model).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from soagen.runtime.model import GeneratedModel


@dataclass(frozen=True)
class Linearisation:
    """A, B of the linearised model and the map from its coordinates to the joints."""

    A: np.ndarray
    """(2 n_ind x 2 n_ind): d/dt [dq_ind; dqd_ind] (1/s, 1/s^2)."""
    B: np.ndarray
    """(2 n_ind x n_u)."""
    N: np.ndarray
    """(n_joints x n_ind): joint displacements of unit independent displacements."""
    independent: list[str]
    rows: list[int]
    """Positions of the independent coordinates in qd (and qdd)."""


@dataclass(frozen=True)
class Mode:
    """One eigenvalue pair: natural frequency (Hz), damping ratio, joint shape (|dq|)."""

    frequency: float
    damping: float
    eigenvalue: complex
    shape: np.ndarray
    """Joint displacements of the mode (complex, n_joints), normalised to max |.| = 1."""


def linearise(
    model: GeneratedModel, q: np.ndarray, qd: np.ndarray, u: np.ndarray, p: list[float]
) -> Linearisation:
    """A and B about the state (q, qd), qd consistent (G qd = 0), input u (see module doc)."""
    F = model.functions
    qd_names = model.info["names"]["qd"]
    ind = [qd_names.index(f"{n}_d") for n in model.info["partition"]["independent"]]
    n_q, n_i = len(q), len(ind)
    x, w = ca.MX.sym("x", n_q + n_i), ca.MX.sym("u", len(u))
    rates = F["ode_ind"](x, w, p)[n_q:, 0]  # qdd_ind
    jac = ca.Function("linearised", [x, w], [ca.jacobian(rates, x), ca.jacobian(rates, w)])
    x0 = np.concatenate([q, np.asarray(qd)[ind]])
    J_x, J_u = (np.asarray(m) for m in jac(x0, u))
    N = np.asarray(F["velocity_map"](q, p))
    n_joints = N.shape[0]
    A = np.zeros((2 * n_i, 2 * n_i))
    A[:n_i, n_i:] = np.eye(n_i)
    A[n_i:, :n_i] = J_x[:, :n_joints] @ N  # positions move along the closure's tangent
    A[n_i:, n_i:] = J_x[:, n_q:]
    B = np.vstack([np.zeros((n_i, len(u))), J_u])
    return Linearisation(A, B, N, list(model.info["partition"]["independent"]), ind)


def modes(lin: Linearisation, smallest: float = 1e-6) -> list[Mode]:
    """The oscillatory and real modes of ``lin``, slowest first (rigid-body ones dropped).

    Eigenvalues with |lambda| < ``smallest`` (rad/s) are the cyclic coordinates' (wheel
    spins, rigid motions on flat ground) and are left out; of a complex pair one is kept.
    """
    values, vectors = np.linalg.eig(lin.A)
    n_i = lin.A.shape[0] // 2
    out = []
    for lam, vec in zip(values, vectors.T, strict=True):
        if abs(lam) < smallest or lam.imag < 0:
            continue
        shape = lin.N @ vec[:n_i]
        shape = shape / shape[np.argmax(np.abs(shape))]
        omega = abs(lam)
        out.append(Mode(omega / (2 * np.pi), -lam.real / omega, complex(lam), shape))
    return sorted(out, key=lambda m: m.frequency)


__all__ = ["Linearisation", "Mode", "linearise", "modes"]
