"""The checks of meaning on a built :class:`~soagen.model.topology.Topology`.

Unique names; grasps (known arms, one load per tip, shares adding up to 1); bases on
links of earlier arms; independent coordinates; force elements; and the physical
plausibility of every value at the parameters' default values (SI units): masses
>= 0 kg, inertias (kg m^2, about the centre of mass) positive semidefinite and obeying
the triangle inequality, rates >= 0, every number finite and at most
:data:`~soagen.model.topology.MAX_MAGNITUDE`, every joint moving some mass. Each problem
is a :class:`~soagen.model.topology.TopologyError` at the line of the entry that breaks
the rule; :func:`soagen.model.parse.check_parameter_values` reruns the value checks.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from soagen.model.expressions import (
    MATH_FUNCTIONS,
    ExpressionError,
    Scalar,
    evaluate_float,
    value_and_gradient,
)
from soagen.model.topology import (
    LOAD_BODY,
    MAX_MAGNITUDE,
    Arm,
    Inertia,
    Joint,
    Link,
    Topology,
    TopologyError,
)
from soagen.model.yaml_lines import _Located, _where


def _iter_named(topology: Topology) -> Iterator[tuple[str, str, int | None]]:
    for arm in topology.arms:
        yield "arm", arm.name, arm.line
        for link in arm.links:
            yield "link", link.name, link.line
            yield "joint", link.joint.name, link.joint.line


def _check_unique_names(topology: Topology, doc: _Located) -> None:
    seen: dict[tuple[str, str], int | None] = {}
    for kind, name, line in _iter_named(topology):
        if (kind, name) in seen:
            first = seen[(kind, name)]
            raise TopologyError(
                doc.file,
                line,
                f"duplicate {kind} name {name!r}"
                + (f" (first used on line {first})" if first else ""),
                f"give every {kind} its own name",
            )
        seen[(kind, name)] = line
        if kind == "link" and LOAD_BODY.fullmatch(name):
            raise TopologyError(
                doc.file,
                line,
                f"link name {name!r} is the name the outputs give a load (load0, load1, ...: "
                "their pose columns and animation)",
                "rename the link",
            )
    owner: dict[str, Joint] = {}
    for joint in topology.joints:
        for name in joint.dof_names:
            if name in owner:
                raise TopologyError(
                    doc.file,
                    joint.line,
                    f"joints {owner[name].name!r} and {joint.name!r} both have a coordinate "
                    f"named {name!r}",
                    "rename one joint (a spherical joint s has coordinates s_1, s_2, s_3)",
                )
            owner[name] = joint


def _eval_or_fail(
    value: Scalar, env: Mapping[str, float], doc: _Located, path: tuple[Any, ...]
) -> float:
    """Value of ``value`` at the parameters' defaults; finite and at most MAX_MAGNITUDE."""
    try:
        result = evaluate_float(value, env)
    except ZeroDivisionError as exc:
        raise doc.error(
            path, f"{_where(path)} divides by zero at the default values", "check the expression"
        ) from exc
    except OverflowError as exc:
        raise doc.error(
            path, f"{_where(path)} overflows at the default values", "check the expression"
        ) from exc
    except (ArithmeticError, ValueError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise doc.error(
            path,
            f"{_where(path)} cannot be evaluated at the default values: {reason}",
            "check the expression, e.g. for sqrt of a negative number",
        ) from exc
    if not math.isfinite(result) or abs(result) > MAX_MAGNITUDE:
        raise doc.error(
            path,
            f"{_where(path)} evaluates to {result:g}",
            f"use a physical value of magnitude at most {MAX_MAGNITUDE:g}",
        )
    return result


def _check_inertia(
    what: str,
    inertia: Inertia,
    mass: float,
    env: Mapping[str, float],
    doc: _Located,
    path: tuple[Any, ...],
) -> None:
    """Inertia positive semidefinite, obeying the triangle inequality, zero without mass."""
    keys = (("ixx", "ixy", "ixz"), ("ixy", "iyy", "iyz"), ("ixz", "iyz", "izz"))
    rows = [
        [_eval_or_fail(v, env, doc, (*path, "inertia", n)) for v, n in zip(row, names, strict=True)]
        for row, names in zip(inertia.rows(), keys, strict=True)
    ]
    moments = np.linalg.eigvalsh(np.array(rows))
    scale = max(1.0, float(np.abs(moments).max()))
    shown = [float(f"{m:.6g}") for m in moments]
    if moments.min() < -1e-12 * scale:
        raise doc.error(
            (*path, "inertia"),
            f"inertia of {what} is not positive semidefinite (principal moments {shown})",
            "check the signs of the products of inertia ixy, ixz, iyz",
        )
    p1, p2, p3 = moments
    if p1 + p2 < p3 - 1e-9 * scale:
        raise doc.error(
            (*path, "inertia"),
            f"inertia of {what} violates the triangle inequality (principal moments {shown})",
            "no body has one principal moment larger than the sum of the other two",
        )
    if mass == 0 and moments.max() > 0:
        raise doc.error(
            (*path, "inertia"),
            f"{what} has inertia but no mass",
            "give it a mass or remove the inertia",
        )


def _check_link(
    link: Link, env: Mapping[str, float], doc: _Located, path: tuple[Any, ...]
) -> float:
    """Check one link's values at the defaults; return its mass."""
    mass = _eval_or_fail(link.mass, env, doc, (*path, "mass"))
    if mass < 0:
        raise doc.error((*path, "mass"), f"negative mass {mass:g} kg", "use a mass >= 0")
    for key, vec in (("offset", link.offset), ("rpy", link.rpy), ("com", link.com)):
        for i, v in enumerate(vec):
            _eval_or_fail(v, env, doc, (*path, key, i))
    _check_inertia(f"link {link.name!r}", link.inertia, mass, env, doc, path)
    joint = link.joint
    for key, rates in (("stiffness", joint.stiffness), ("damping", joint.damping)):
        for v in rates:
            if _eval_or_fail(v, env, doc, (*path, "joint", key)) < 0:
                raise doc.error(
                    (*path, "joint", key),
                    f"joint {joint.name!r} has a negative {key}",
                    "use rates >= 0 (a negative spring or damper adds energy)",
                )
    for v in joint.rest:
        _eval_or_fail(v, env, doc, (*path, "joint", "rest"))
    return mass


def _carried_mass(topology: Topology, masses: list[list[float]]) -> list[list[float]]:
    """Mass moved by each joint, at the parameters' defaults.

    Its link, the links after it, the shares of loads carried at the arm's tip and arms
    whose bases sit on those links.
    """
    env = topology.parameter_defaults
    tip_load = {a: 0.0 for a in range(len(topology.arms))}
    index = {arm.name: a for a, arm in enumerate(topology.arms)}
    for load in topology.loads:
        for grasp in load.grasps:
            tip_load[index[grasp.arm]] += grasp.share * max(0.0, evaluate_float(load.mass, env))
    carried = [[0.0] * len(arm.links) for arm in topology.arms]
    for a in reversed(range(len(topology.arms))):
        arm = topology.arms[a]
        total = tip_load[a]
        for k in reversed(range(len(arm.links))):
            riders = sum(
                carried[b][0]
                for b, other in enumerate(topology.arms)
                if other.base_body == arm.links[k].name
            )
            total += masses[a][k] + riders
            carried[a][k] = total
    return carried


def _check_mass_properties(topology: Topology, doc: _Located) -> None:
    """Check values at the parameter defaults.

    Masses >= 0; inertias positive semidefinite and obeying the triangle inequality;
    rates >= 0; every number finite and of physical size; every joint moves some mass.
    """
    env = topology.parameter_defaults
    masses: list[list[float]] = []
    for a, arm in enumerate(topology.arms):
        masses.append([])
        for k, link in enumerate(arm.links):
            masses[a].append(_check_link(link, env, doc, ("arms", a, "links", k)))
        if arm.rolling is not None:
            where = ("arms", a, "base", "rolling")
            _eval_or_fail(arm.rolling.ground, env, doc, (*where, "ground"))
            if _eval_or_fail(arm.rolling.radius, env, doc, (*where, "radius")) <= 0:
                raise doc.error(
                    (*where, "radius"), "a wheel radius must be positive", "give radius > 0"
                )
            if arm.rolling.terrain is not None:
                at_origin = {**env, "x": 0.0, "y": 0.0}
                _eval_or_fail(arm.rolling.terrain, at_origin, doc, (*where, "terrain"))
                try:  # its gradient is generated too: exponents must not depend on x, y
                    value_and_gradient(arm.rolling.terrain, env, {"x": 0.0, "y": 0.0},
                                       MATH_FUNCTIONS)  # fmt: skip
                except ExpressionError as exc:
                    raise doc.error(
                        (*where, "terrain"),
                        f"{_where((*where, 'terrain'))}: {exc}",
                        "write powers of x and y with constant exponents (x**2, not 2**x)",
                    ) from exc
            if _eval_or_fail(arm.rolling.resistance, env, doc, (*where, "resistance")) < 0:
                raise doc.error(
                    (*where, "resistance"),
                    "a rolling-resistance coefficient must be >= 0",
                    "give resistance >= 0",
                )
            speed = _eval_or_fail(
                arm.rolling.resistance_speed, env, doc, (*where, "resistance_speed")
            )
            if speed <= 0:
                raise doc.error(
                    (*where, "resistance_speed"),
                    "the rolling-resistance smoothing speed must be positive",
                    "give resistance_speed > 0 (rad/s)",
                )
            if arm.rolling.law is not None:
                _check_tire_law(arm, a, env, doc)
        for key, place in (("base", arm.base), ("tip", arm.tip)):
            for part, vec in (("position", place.position), ("rpy", place.rpy)):
                for i, v in enumerate(vec):
                    _eval_or_fail(v, env, doc, ("arms", a, key, part, i))
    for i, g in enumerate(topology.gravity):
        _eval_or_fail(g, env, doc, ("gravity", i))
    if not any(m > 0 for arm_masses in masses for m in arm_masses):
        raise doc.error(("arms",), "every link is massless", "give the links their masses")
    carried = _carried_mass(topology, masses)
    for a, arm in enumerate(topology.arms):
        for k, link in enumerate(arm.links):
            if link.joint.nv and carried[a][k] <= 0:
                raise doc.error(
                    ("arms", a, "links", k, "joint"),
                    f"joint {link.joint.name!r} moves only massless links "
                    "(its row of the mass matrix would be zero)",
                    f"give link {link.name!r} or a link after it a mass, or make the joint fixed",
                )


_TIRE_LAW_RANGES = {
    "mu": (0.0, math.inf, "a peak friction coefficient mu > 0"),
    "C_x": (0.0, 2.0, "a shape factor 0 < C_x <= 2 (above 2 the force reverses)"),
    "C_y": (0.0, 2.0, "a shape factor 0 < C_y <= 2 (above 2 the force reverses)"),
    "K_x": (0.0, math.inf, "a slip stiffness per unit load K_x > 0"),
    "K_y": (0.0, math.inf, "a cornering stiffness per unit load K_y > 0"),
    "load_floor": (0.0, math.inf, "a load floor N_0 > 0 (N)"),
    "speed_floor": (0.0, math.inf, "a speed floor v_0 > 0 (m/s)"),
}


def _check_tire_law(arm: Arm, a: int, env: Mapping[str, float], doc: _Located) -> None:
    """A slip law's data in range, its two springs alike: same k > 0 and c, rest 0."""
    assert arm.rolling is not None and arm.rolling.law is not None
    law, where = arm.rolling.law, ("arms", a, "base", "rolling", "law")
    for key, (low, high, what) in _TIRE_LAW_RANGES.items():
        value = _eval_or_fail(getattr(law, key), env, doc, (*where, key))
        if not low < value <= high:
            raise doc.error((*where, key), f"law.{key} is {value:g}", f"give {what}")
    index = {link.joint.name: k for k, link in enumerate(arm.links)}
    first = arm.links[index[law.springs[0]]].joint
    for name in law.springs:
        k = index[name]
        joint, at = arm.links[k].joint, ("arms", a, "links", k, "joint")
        stiffness = _eval_or_fail(joint.stiffness[0], env, doc, (*at, "stiffness"))
        if stiffness <= 0:
            raise doc.error(
                (*at, "stiffness"),
                f"the tire spring {name!r} of a slip law needs a stiffness > 0",
                "give the horizontal tire spring rate k (N/m): sigma = K / k",
            )
        for key in ("stiffness", "damping"):
            mine = _eval_or_fail(getattr(joint, key)[0], env, doc, (*at, key))
            theirs = _eval_or_fail(getattr(first, key)[0], env, doc, (*at, key))
            if mine != theirs:
                raise doc.error(
                    (*at, key),
                    f"the tire springs {law.springs[0]!r} and {name!r} have different {key}",
                    f"give both horizontal tire springs the same {key} (the law turns them "
                    "with the wheel's heading)",
                )
        if _eval_or_fail(joint.rest[0], env, doc, (*at, "rest")) != 0.0:
            raise doc.error(
                (*at, "rest"),
                f"the tire spring {name!r} of a slip law has a rest deflection",
                "remove rest (the patch relaxes towards zero deflection)",
            )


def _check_grasps(topology: Topology, doc: _Located) -> None:
    """Loads: masses and inertias valid; every grasp names an arm; one load per arm tip."""
    env = topology.parameter_defaults
    arms = {arm.name for arm in topology.arms}
    holder: dict[str, str] = {}
    seen: set[str] = set()
    for i, load in enumerate(topology.loads):
        path = ("loads", i)
        if load.name in seen:
            raise TopologyError(
                doc.file,
                load.line,
                f"duplicate load name {load.name!r}",
                "give every load its own name",
            )
        seen.add(load.name)
        mass = _eval_or_fail(load.mass, env, doc, (*path, "mass"))
        if mass < 0:
            raise doc.error((*path, "mass"), f"negative mass {mass:g} kg", "use a mass >= 0")
        _check_inertia(f"load {load.name!r}", load.inertia, mass, env, doc, path)
        for j, grasp in enumerate(load.grasps):
            where = (*path, "grasps", j, "arm")
            if grasp.arm not in arms:
                close = difflib.get_close_matches(grasp.arm, sorted(arms), n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise doc.error(
                    where,
                    f"grasp names unknown arm {grasp.arm!r}",
                    f"{hint}arms are: {', '.join(sorted(arms))}",
                )
            if grasp.arm in holder:
                raise doc.error(
                    where,
                    f"the tip of arm {grasp.arm!r} already holds {holder[grasp.arm]!r}",
                    "an arm tip can hold one load once",
                )
            holder[grasp.arm] = load.name
            if j == 0 and grasp.kind != "rigid":
                raise doc.error(
                    (*path, "grasps", j, "type"),
                    f"the first grasp of {load.name!r} is {grasp.kind}; it carries the load",
                    "make the first grasp rigid, or list a rigid grasp first",
                )
            for key, vec in (("position", grasp.position), ("rpy", grasp.rpy)):
                for k, v in enumerate(vec):
                    _eval_or_fail(v, env, doc, (*path, "grasps", j, key, k))
            if grasp.share < 0 or (grasp.share > 0 and grasp.kind != "rigid"):
                raise doc.error(
                    (*path, "grasps", j, "share"),
                    f"share {grasp.share:g} on a {grasp.kind} grasp",
                    "shares are fractions >= 0, and only rigid grasps carry inertia",
                )
        total = sum(g.share for g in load.grasps)
        if abs(total - 1.0) > 1e-12:
            raise doc.error(
                (*path, "grasps"),
                f"the shares of {load.name!r} add up to {total:g}",
                "make the grasps' shares add up to 1 (a missing share is 0)",
            )


def _check_supports(topology: Topology, doc: _Located) -> None:
    """An arm's base body must be a link of an earlier arm (so the tree is built in order)."""
    earlier: set[str] = set()
    for a, arm in enumerate(topology.arms):
        if arm.base_body and arm.base_body not in earlier:
            later = {lk.name for other in topology.arms[a:] for lk in other.links}
            fix = (
                f"list arm {arm.name!r} after the arm of link {arm.base_body!r}"
                if arm.base_body in later
                else "name a link of an earlier arm"
            )
            raise doc.error(
                ("arms", a, "base", "body"),
                f"base body {arm.base_body!r} is not a link of an earlier arm",
                fix,
            )
        earlier |= {link.name for link in arm.links}


def _check_independent(topology: Topology, doc: _Located) -> None:
    """Requested independent coordinates must be real joint coordinates, each once."""
    names = topology.state_names
    for i, name in enumerate(topology.independent):
        if name not in names:
            close = difflib.get_close_matches(name, names, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise doc.error(
                ("independent", i),
                f"{name!r} is not a joint coordinate",
                f"{hint}coordinates are: {', '.join(names)}",
            )
        if name in topology.independent[:i]:
            raise doc.error(("independent", i), f"{name!r} is listed twice", "list it once")
    if topology.independent and not topology.loads:
        raise doc.error(
            ("independent",),
            "independent coordinates without loads",
            "a tree's coordinates are all independent; remove the key",
        )


def _check_forces(topology: Topology, doc: _Located) -> None:
    """Force elements: unique names, known bodies, physical rates, nonzero directions."""
    env = topology.parameter_defaults
    bodies = {link.name for arm in topology.arms for link in arm.links}
    bodies |= {load.name for load in topology.loads}
    seen: set[str] = set()
    for i, element in enumerate(topology.forces):
        path = ("forces", i)
        if element.name in seen:
            raise doc.error(
                (*path, "name"),
                f"duplicate force element name {element.name!r}",
                "give every force element its own name",
            )
        seen.add(element.name)
        for end, key in zip(
            element.ends, ("at",) if element.kind == "force" else ("from", "to"), strict=True
        ):
            if end.body and end.body not in bodies:
                close = difflib.get_close_matches(end.body, sorted(bodies), n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise doc.error(
                    (*path, key, "body"),
                    f"unknown body {end.body!r}",
                    f"{hint}use a link or load name, or omit body for the world",
                )
            for k, v in enumerate(end.point):
                _eval_or_fail(v, env, doc, (*path, key, "point", k))
        for key in ("stiffness", "cubic_stiffness", "damping", "free_length"):
            if _eval_or_fail(getattr(element, key), env, doc, (*path, key)) < 0:
                raise doc.error(
                    (*path, key), f"{element.name!r} has a negative {key}", "use a value >= 0"
                )
        if element.kind == "force":
            d = [
                _eval_or_fail(v, env, doc, (*path, "direction", k))
                for k, v in enumerate(element.direction)
            ]
            if math.hypot(*d) < 1e-12:
                raise doc.error(
                    (*path, "direction"), "the force direction is zero", "give a nonzero direction"
                )
            _eval_or_fail(element.magnitude, env, doc, (*path, "magnitude"))
        elif all(not end.body for end in element.ends):
            raise doc.error(
                path,
                f"{element.name!r} joins the world to itself",
                "attach at least one end to a body",
            )
