# The two-wheeled cart of the pseudo-joint paper (seed 000, §IV-V), with the numbers of
# the reference specification (see docs/two_wheeled_cart.md). World: x forward, y left,
# z up; flat ground z = 0.
#
# Each wheel is an arm: its base is the ground contact (a rolling base: the wheel's
# material point there has zero velocity), a 3-DOF spherical joint at the contact
# (heading, camber, spin), the wheel as the one link (its frame at the wheel centre),
# the actuator joint, and two pseudo joints in the body frame (sliders along the body's
# z and y: each arm alone can move its tip in only 4 of 6 directions, and these are the
# two `soagen info` proposes).
# The tip is the wheel centre in body axes; the body is the common load held rigidly by
# both tips, its inertia shared half and half so that each hub joint moves inertia.
#
# The actuator joint turns about -y (body relative to wheel), so its torque tau_hub acts
# on the wheel about +y and on the body about -y: tau_i of the specification.
# Joint DOF 8, pseudo 4, closure + lock rows 10 of rank 9: 3 independent DOF (two wheel
# spins and the body pitch), not the paper's 2 (docs/two_wheeled_cart.md says why).
name: two_wheeled_cart
description: two-wheeled cart (inverted pendulum for h > 0), rolling without slip
parameters:
  h: {value: 0.2, unit: m, description: height of the body's centre of mass above the axle}
arms:
  - name: left
    base: {rolling: {radius: 0.25}}
    links:
      - name: wheel_left
        joint: {type: spherical, sequence: zxy}
        mass: 2.0
        inertia: {ixx: 0.03125, iyy: 0.0625, izz: 0.03125}
      - {name: hub_left, joint: {type: revolute, axis: [0, -1, 0], actuated: true}, mass: 0}
      - {name: pz_left, joint: {type: pseudo, motion: prismatic, axis: [0, 0, 1]}, mass: 0}
      - {name: py_left, joint: {type: pseudo, motion: prismatic, axis: [0, 1, 0]}, mass: 0}
  - name: right
    base: {rolling: {radius: 0.25}}
    links:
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
