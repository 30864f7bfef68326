"""The columns of a run's CSV for a model: state, world poses of the bodies, energies, forces.

Model-level only (no scenario): names from model.json, values from the model's functions;
angles are the ZYX Euler angles of each body's rotation (rad), lengths m, forces N.
"""

from __future__ import annotations

import numpy as np

from soagen.model.topology import load_body
from soagen.runtime.model import GeneratedModel


def state_values(model: GeneratedModel, x: np.ndarray) -> dict[str, float]:
    """The state x = [q; qd] by name: coordinates (names.q) and rates (names.qd)."""
    names = model.info["names"]
    return dict(zip([*names["q"], *names["qd"]], np.asarray(x).tolist(), strict=True))


def euler_zyx(R: np.ndarray) -> tuple[float, float, float]:
    """(yaw, pitch, roll) of R = Rz(yaw) Ry(pitch) Rx(roll) (rad; pitch in [-pi/2, pi/2])."""
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    return float(np.arctan2(R[1, 0], R[0, 0])), pitch, float(np.arctan2(R[2, 1], R[2, 2]))


def load_bodies(model: GeneratedModel) -> list[str]:
    """The loads as the outputs name them: load0, load1, ..."""
    return [load_body(k) for k in range(model.functions["kinematics"].size2_out("p_loads"))]


def bodies(model: GeneratedModel) -> list[str]:
    """Every link (arm by arm, base to tip), then load0, load1, ...: the posed bodies."""
    links = [link for arm in model.info["arms"] for link in arm["links"]]
    return [*links, *load_bodies(model)]


def output_columns(model: GeneratedModel) -> list[str]:
    """Names of the CSV columns after t, in the order :func:`output_row` fills them."""
    F, names = model.functions, model.info["names"]
    cols = [
        *names["q"],
        *names["qd"],
        *(f"{n}_dd" for n in joint_names(model)),
        *names["tau"],
    ]
    for body in bodies(model):
        cols += [f"{body}_{c}" for c in ("x", "y", "z", "yaw", "pitch", "roll")]
    cols += ["E_kin", "E_pot", "E_total"]
    if "grasp_wrenches" in F:
        cols += [f"grasp{g}_{c}" for g in range(F["grasp_wrenches"].size2_out(0))
                 for c in ("tx", "ty", "tz", "fx", "fy", "fz")]  # fmt: skip
    if "pseudo_torques" in F:
        cols += [f"T_{n}" for n in names["pseudo"]]
    if "contact_forces" in F:
        wheels = [c.removesuffix("_contact_x") for c in names["contacts"][::2]]
        cols += [f"{w}_{c}" for w in wheels for c in ("longitudinal", "lateral", "normal")]
        cols += [f"contact_total_{c}" for c in ("x", "y", "z")]
    if "tire_slip" in F:  # per slip tire: transient slips, patch sliding, friction power
        cols += [f"{w}_{c}" for w in names["slip_tires"]
                 for c in ("kappa", "alpha", "slide_x", "slide_y", "P_slide")]  # fmt: skip
    if "outputs" in F:
        cols += list(names["outputs"])
    return cols


def output_row(model: GeneratedModel, x: np.ndarray, u: list[float], p: list[float]) -> list[float]:
    """Every output at state x and input u: the values of :func:`output_columns`."""
    F = model.functions
    n = len(model.info["names"]["q"])
    q, qd = x[:n], x[n:]
    row = [*x, *F["fd"](q, qd, u, p).full().ravel(), *u]
    kin = F["kinematics"](q=q, qd=qd, p=p)
    for frames in ("links", "loads"):  # world pose of every body: origin, ZYX angles
        positions, rotations = kin[f"p_{frames}"].full(), kin[f"R_{frames}"].full()
        for k in range(positions.shape[1]):
            row += [*positions[:, k], *euler_zyx(rotations[:, 3 * k : 3 * k + 3])]
    e_kin, e_pot = (float(v) for v in F["energy"](q, qd, p))
    row += [e_kin, e_pot, e_kin + e_pot]
    if "grasp_wrenches" in F:
        row += list(F["grasp_wrenches"](q, qd, u, p).full().T.ravel())
    if "pseudo_torques" in F:
        row += list(F["pseudo_torques"](q, qd, u, p).full().ravel())
    if "contact_forces" in F:
        per_wheel, total = F["contact_forces"](q, qd, u, p)
        row += [*per_wheel.full().T.ravel(), *total.full().ravel()]
    if "tire_slip" in F:
        tires = F["tire_slip"](q=q, qd=qd, p=p)
        slip, slide, power = (tires[k].full() for k in ("slip", "v_slide", "P_slide"))
        for k in range(slip.shape[1]):
            row += [*slip[:, k], *slide[:, k], power[0, k]]
    if "outputs" in F:
        row += list(F["outputs"](q, qd, u, p).full().ravel())
    return row


def joint_names(model: GeneratedModel) -> list[str]:
    """The joints' coordinate names (those of qd): q without the rolling contacts."""
    return [n.removesuffix("_d") for n in model.info["names"]["qd"]]
