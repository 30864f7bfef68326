# A body on two wheels with slip tires (the tire law of docs/topology.md, "Tire laws"):
# the two-wheeled cart's wheels and body (examples/two_wheeled_cart.yaml, body centre of
# mass below the axle so it stands), each wheel on a point-contact tire (massless
# horizontal springs along world x, y and a unilateral vertical spring) whose horizontal
# springs follow the Magic Formula with relaxation. For tests/test_slip_tire.py.
name: slip_tire_cart
description: two-wheeled body on Magic Formula slip tires
parameters:
  h: {value: -0.1, unit: m, description: body centre of mass above the axle}
  r: {value: 0.25, unit: m}
  k_xy: {value: 20000.0, unit: N/m}
  c_xy: {value: 50.0, unit: N s/m}
  k_z: {value: 40000.0, unit: N/m}
  c_z: {value: 40.0, unit: N s/m}
  z0: {value: 0.0, unit: m, description: vertical tire spring's free length}
  mu: {value: 0.9}
  C_x: {value: 1.65}
  C_y: {value: 1.3}
  K_x: {value: 30.0, description: longitudinal slip stiffness per unit load}
  K_y: {value: 12.0, description: cornering stiffness per unit load (per rad)}
  N_0: {value: 5.0, unit: N, description: load floor}
  v_0: {value: 0.1, unit: m/s, description: speed floor}
  f_r: {value: 0.0, description: rolling resistance}
  push: {value: 0.0, unit: N, description: sideways force on the body}
  bump: {value: 0.0, unit: m, description: "terrain amplitude: h = bump sin(2 pi x / 0.5)"}
arms:
  - name: left
    base: {rolling: {radius: r, tire: tire_z_l, resistance: f_r, terrain: "bump*sin(2*pi*x/0.5)",
                     law: {type: magic_formula, springs: [tire_x_l, tire_y_l], mu: mu,
                           C_x: C_x, C_y: C_y, K_x: K_x, K_y: K_y, load_floor: N_0,
                           speed_floor: v_0}}}
    links:
      - {name: tire_x_l, joint: {type: prismatic, axis: [1, 0, 0], stiffness: k_xy, damping: c_xy}, mass: 0}
      - {name: tire_y_l, joint: {type: prismatic, axis: [0, 1, 0], stiffness: k_xy, damping: c_xy}, mass: 0}
      - {name: tire_z_l, joint: {type: prismatic, axis: [0, 0, 1], stiffness: k_z, damping: c_z, rest: z0, unilateral: true}, mass: 0}
      - name: wheel_left
        joint: {type: spherical, sequence: zxy}
        mass: 2.0
        inertia: {ixx: 0.03125, iyy: 0.0625, izz: 0.03125}
      - {name: hub_left, joint: {type: revolute, axis: [0, -1, 0], actuated: true}, mass: 0}
      - {name: pz_left, joint: {type: pseudo, motion: prismatic, axis: [0, 0, 1]}, mass: 0}
      - {name: py_left, joint: {type: pseudo, motion: prismatic, axis: [0, 1, 0]}, mass: 0}
  - name: right
    base: {rolling: {radius: r, tire: tire_z_r, resistance: f_r, terrain: "bump*sin(2*pi*x/0.5)",
                     law: {type: magic_formula, springs: [tire_x_r, tire_y_r], mu: mu,
                           C_x: C_x, C_y: C_y, K_x: K_x, K_y: K_y, load_floor: N_0,
                           speed_floor: v_0}}}
    links:
      - {name: tire_x_r, joint: {type: prismatic, axis: [1, 0, 0], stiffness: k_xy, damping: c_xy}, mass: 0}
      - {name: tire_y_r, joint: {type: prismatic, axis: [0, 1, 0], stiffness: k_xy, damping: c_xy}, mass: 0}
      - {name: tire_z_r, joint: {type: prismatic, axis: [0, 0, 1], stiffness: k_z, damping: c_z, rest: z0, unilateral: true}, mass: 0}
      - name: wheel_right
        joint: {type: spherical, sequence: zxy}
        mass: 2.0
        inertia: {ixx: 0.03125, iyy: 0.0625, izz: 0.03125}
      - {name: hub_right, joint: {type: revolute, axis: [0, -1, 0], actuated: true}, mass: 0}
      - {name: pz_right, joint: {type: pseudo, motion: prismatic, axis: [0, 0, 1]}, mass: 0}
      - {name: py_right, joint: {type: pseudo, motion: prismatic, axis: [0, 1, 0]}, mass: 0}
loads:
  - name: body
    mass: 8.0
    com: [0, 0, h]
    inertia: {ixx: 0.4, iyy: 0.3, izz: 0.25}
    grasps:
      - {arm: left, position: [0, 0.3, 0], share: 0.5}
      - {arm: right, position: [0, -0.3, 0], share: 0.5}
forces:
  - {name: push, type: force, at: {body: body, point: [0, 0, -0.25]}, direction: [0, 1, 0],
     frame: world, magnitude: push}  # at the ground under the axle centre
