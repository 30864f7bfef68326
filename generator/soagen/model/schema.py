"""JSON Schema of the topology file (structure only; builder.py and checks.py check meaning).

``soagen schema`` prints it, so that editors can offer completion and checking (e.g. the
YAML language server with ``# yaml-language-server: $schema=topology.schema.json``); the
loader validates every file against it before building the model. docs/topology.md
explains each field.
"""

from __future__ import annotations

from typing import Any

JOINT_TYPES: tuple[str, ...] = ("revolute", "prismatic", "spherical", "fixed", "pseudo")

_NAME = {
    "type": "string",
    "pattern": r"^[A-Za-z_][A-Za-z0-9_]*$",
    "description": "ASCII letters, digits and _, not starting with a digit",
}
_SCALAR = {
    "type": ["number", "string"],
    "description": "a number, a parameter name, or an arithmetic expression of parameters",
}
_VEC3 = {"type": "array", "items": _SCALAR, "minItems": 3, "maxItems": 3}
_PLACEMENT: dict[str, Any] = {
    "type": "object",
    "additionalProperties": False,
    "properties": {
        "position": {**_VEC3, "description": "origin, in the parent frame (m)"},
        "rpy": {
            **_VEC3,
            "description": "fixed roll-pitch-yaw (rad): R = Rz(yaw) Ry(pitch) Rx(roll)",
        },
    },
}
_INERTIA = {
    "type": "object",
    "description": "inertia about the centre of mass, in link axes (kg m^2)",
    "additionalProperties": False,
    "required": ["ixx", "iyy", "izz"],
    "properties": {
        **{k: {**_SCALAR, "description": f"{k}, kg m^2"} for k in ("ixx", "iyy", "izz")},
        **{
            k: {**_SCALAR, "description": f"{k}: off-diagonal tensor entry, kg m^2, default 0"}
            for k in ("ixy", "ixz", "iyz")
        },
    },
}
_PER_DOF = {"oneOf": [_SCALAR, {"type": "array", "items": _SCALAR, "minItems": 1}]}
_JOINT = {
    "type": "object",
    "description": "the joint between the parent (previous link or base) and this link",
    "additionalProperties": False,
    "required": ["type"],
    "properties": {
        "name": {**_NAME, "description": "joint name (default: the link's name)"},
        "type": {
            "enum": list(JOINT_TYPES),
            "description": "revolute (1 DOF), prismatic (1), spherical (3) or fixed (0)",
        },
        "axis": {
            "type": "array",
            "items": {"type": "number"},
            "minItems": 3,
            "maxItems": 3,
            "description": "joint axis in the joint frame (revolute, prismatic); normalised",
        },
        "motion": {
            "enum": ["revolute", "prismatic"],
            "description": "pseudo joints: the motion they stand for (default revolute)",
        },
        "sequence": {
            "type": "string",
            "pattern": "^[xyz]{3}$",
            "description": "spherical: intrinsic rotation axes of its three angles, default zxy",
        },
        "actuated": {"type": "boolean", "description": "its DOF are inputs tau"},
        "stiffness": {**_PER_DOF, "description": "spring rate, N m/rad or N/m, per DOF"},
        "rest": {**_PER_DOF, "description": "spring free position, rad or m, per DOF"},
        "damping": {**_PER_DOF, "description": "damper rate, N m s/rad or N s/m, per DOF"},
        "torque": {**_PER_DOF, "description": "constant applied torque or force, per DOF"},
        "unilateral": {
            "type": "boolean",
            "description": "spring and damper push only, only while q < rest (a contact)",
        },
    },
}
_LINK = {
    "type": "object",
    "additionalProperties": False,
    "required": ["name", "joint", "mass"],
    "properties": {
        "name": {**_NAME, "description": "link name, unique in the model"},
        "joint": _JOINT,
        "offset": {**_VEC3, "description": "l_{k-1,k}: from O_{k-1} to O_k, parent axes (m)"},
        "rpy": {**_VEC3, "description": "fixed rotation of the joint frame in the parent"},
        "mass": {**_SCALAR, "description": "kg"},
        "com": {**_VEC3, "description": "l_{k,c}: from O_k to the centre of mass (m)"},
        "inertia": _INERTIA,
    },
}
_TIRE_LAW: dict[str, Any] = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type"],
    "properties": {
        "type": {
            "enum": ["no_slip", "magic_formula"],
            "description": "no_slip (the patch never slides, default) or magic_formula",
        },
        "springs": {
            "type": "array",
            "items": _NAME,
            "minItems": 2,
            "maxItems": 2,
            "description": "the two horizontal prismatic tire joints (orthogonal axes, equal "
            "stiffness and damping) that become the relaxation element",
        },
        "mu": {**_SCALAR, "description": "peak friction coefficient (D = mu N)"},
        "C_x": {**_SCALAR, "description": "longitudinal shape factor C, 0 < C <= 2"},
        "C_y": {**_SCALAR, "description": "lateral shape factor C, 0 < C <= 2"},
        "K_x": {
            **_SCALAR,
            "description": "longitudinal slip stiffness per unit normal load (K = K_x N)",
        },
        "K_y": {
            **_SCALAR,
            "description": "cornering stiffness per unit normal load, per rad (K = K_y N)",
        },
        "load_floor": {
            **_SCALAR,
            "description": "N_0 (N): below it the relaxation length stops shrinking",
        },
        "speed_floor": {
            **_SCALAR,
            "description": "v_0 (m/s) smoothing |V_x| to sqrt(V_x^2 + v_0^2), 0.1",
        },
    },
    "description": "the horizontal tire springs' slip law (absent: no_slip)",
}
_ARM: dict[str, Any] = {
    "type": "object",
    "additionalProperties": False,
    "required": ["name", "links"],
    "properties": {
        "name": {**_NAME, "description": "arm name, unique in the model"},
        "base": {
            **_PLACEMENT,
            "properties": {
                **_PLACEMENT["properties"],
                "body": {**_NAME, "description": "a link of an earlier arm the base sits on"},
                "rolling": {
                    "type": "object",
                    "additionalProperties": False,
                    "required": ["radius"],
                    "properties": {
                        "radius": {**_SCALAR, "description": "wheel radius (m)"},
                        "ground": {**_SCALAR, "description": "ground plane height z (m), 0"},
                        "tire": {
                            **_NAME,
                            "description": "the vertical prismatic tire joint before the "
                            "wheel whose spring the terrain and the resistance use",
                        },
                        "terrain": {
                            **_SCALAR,
                            "description": "terrain height h(x, y) above the ground plane "
                            "(m), over parameters and the contact's x, y: lifts the tire "
                            "spring's ground end",
                        },
                        "resistance": {
                            **_SCALAR,
                            "description": "rolling-resistance coefficient f_r: spin torque "
                            "f_r N r against the spin (N the tire's normal force)",
                        },
                        "resistance_speed": {
                            **_SCALAR,
                            "description": "spin rate (rad/s) smoothing the resistance's sign, 0.1",
                        },
                        "law": _TIRE_LAW,
                    },
                    "description": "the base is the ground contact of a wheel (the first "
                    "link that is not prismatic; prismatic links before it are the tire) "
                    "rolling without slip on the plane z = ground",
                },
            },
            "description": "base frame O_0 in the world frame, or in the frame of `body`; "
            "or a rolling contact",
        },
        "links": {
            "type": "array",
            "items": _LINK,
            "minItems": 1,
            "description": "links from base to tip",
        },
        "tip": {**_PLACEMENT, "description": "tip frame in the last link's frame"},
    },
}
_URDF_ARM = {
    "type": "object",
    "additionalProperties": False,
    "required": ["name", "urdf"],
    "properties": {
        "name": {**_NAME, "description": "arm name, unique in the model"},
        "urdf": {"type": "string", "description": "URDF file, relative to the topology file"},
        "root": {"type": "string", "description": "URDF link of the base frame (its root)"},
        "tip": {"type": "string", "description": "URDF link of the tip frame"},
        "base": _ARM["properties"]["base"],
        "prefix": {"type": "string", "description": "put before every link and joint name"},
        "actuated": {"type": "boolean", "description": "the joints are inputs tau (true)"},
        "friction": {"type": "boolean", "description": "friction added as damping (true)"},
        "friction_speed": {
            "type": "number",
            "exclusiveMinimum": 0,
            "description": "rad/s or m/s: damping += friction / friction_speed (1)",
        },
    },
    "description": "an arm read from a URDF: the chain root -> tip (docs/topology.md, URDF arms)",
}
_GRASP = {
    "type": "object",
    "additionalProperties": False,
    "required": ["arm"],
    "properties": {
        "arm": {**_NAME, "description": "the arm whose tip frame holds the load"},
        "type": {
            "enum": ["rigid", "ball", "revolute"],
            "description": "rigid (6 constraints), ball (3: the points coincide) or revolute "
            "(5: hinge about the grasp frame's z); a load's first grasp is rigid",
        },
        "position": {**_VEC3, "description": "tip frame origin in the load frame (m)"},
        "rpy": {**_VEC3, "description": "tip frame orientation in the load frame (rad)"},
        "share": {
            "type": "number",
            "minimum": 0,
            "maximum": 1,
            "description": "fraction of the load's inertia this rigid grasp's tip carries in "
            "the tree (shares add up to 1; default: all on the first grasp)",
        },
    },
}
_LOAD = {
    "type": "object",
    "additionalProperties": False,
    "required": ["name", "mass", "grasps"],
    "properties": {
        "name": {**_NAME, "description": "load name, unique among loads"},
        "mass": {**_SCALAR, "description": "kg"},
        "com": {**_VEC3, "description": "centre of mass in the load frame (m)"},
        "inertia": _INERTIA,
        "grasps": {
            "type": "array",
            "items": _GRASP,
            "minItems": 1,
            "description": "the arm tips holding the load; two or more close kinematic loops",
        },
    },
}
_ATTACHMENT = {
    "type": "object",
    "additionalProperties": False,
    "properties": {
        "body": {**_NAME, "description": "a link or load name; omitted: the world"},
        "point": {**_VEC3, "description": "in the body's frame (or the world's), m"},
    },
}
_FORCE = {
    "type": "object",
    "additionalProperties": False,
    "required": ["name", "type"],
    "properties": {
        "name": {**_NAME, "description": "force element name, unique among them"},
        "type": {
            "enum": ["spring", "damper", "spring_damper", "force"],
            "description": "spring/damper between two points, or a force at one point",
        },
        "from": {**_ATTACHMENT, "description": "first end (spring, damper)"},
        "to": {**_ATTACHMENT, "description": "second end (spring, damper)"},
        "stiffness": {**_SCALAR, "description": "N/m"},
        "cubic_stiffness": {**_SCALAR, "description": "N/m^3: F = k d + k3 d^3"},
        "free_length": {**_SCALAR, "description": "m"},
        "damping": {**_SCALAR, "description": "N s/m, along the line of the two ends"},
        "at": {**_ATTACHMENT, "description": "application point (force)"},
        "direction": {**_VEC3, "description": "force direction (normalised), see frame"},
        "frame": {"enum": ["body", "world"], "description": "axes of direction (body)"},
        "magnitude": {**_SCALAR, "description": "N (constant force)"},
        "input": {"type": "boolean", "description": "the magnitude is an entry of tau"},
    },
}
_PARAMETER = {
    "oneOf": [
        {"type": "number"},
        {
            "type": "object",
            "additionalProperties": False,
            "required": ["value"],
            "properties": {
                "value": {"type": "number", "description": "default value"},
                "unit": {"type": "string"},
                "description": {"type": "string"},
            },
        },
    ]
}

SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://soagen.invalid/topology.schema.json",
    "title": "soagen topology",
    "type": "object",
    "additionalProperties": False,
    "required": ["name", "arms"],
    "properties": {
        "name": {**_NAME, "description": "model name; prefixes every generated function"},
        "description": {"type": "string", "description": "free text, copied to model.json"},
        "gravity": {**_VEC3, "description": "world frame (m/s^2), default [0, 0, -9.81]"},
        "parameters": {
            "type": "object",
            "description": "name -> default value or {value, unit, description}; input p",
            "propertyNames": _NAME,
            "additionalProperties": _PARAMETER,
        },
        "arms": {
            "type": "array",
            "items": {
                "if": {"type": "object", "required": ["urdf"]},
                "then": _URDF_ARM,
                "else": _ARM,
            },
            "minItems": 1,
            "description": "serial chains, each on a fixed base",
        },
        "forces": {
            "type": "array",
            "items": _FORCE,
            "description": "force elements: springs, dampers, constant or input forces",
        },
        "independent": {
            "type": "array",
            "items": _NAME,
            "description": "closed chains: the joint coordinates to keep as independent "
            "(default: chosen for the best-conditioned E_dep)",
        },
        "loads": {
            "type": "array",
            "items": _LOAD,
            "description": "common loads: rigid bodies held by arm tips (closed chains)",
        },
        "outputs": {
            "type": "object",
            "propertyNames": _NAME,
            "additionalProperties": _SCALAR,
            "description": "derived outputs: name -> expression over parameters, "
            "coordinates, rates (<name>_d) and rolling contacts' forces "
            "(<arm>_longitudinal, _lateral, _normal); the generated function outputs",
        },
    },
}
