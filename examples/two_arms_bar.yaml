# Two 4-DOF arms holding a bar: each arm alone cannot move its tip in all six
# directions (kinematically deficient), so, as in the pseudo-joint paper, each wrist
# gets two pseudo joints before its last joint. They are held at zero; their torques are the internal torques
# of the wrists. Tree coordinates 12 (8 real + 4 pseudo), closure rows 6: 2 DOF remain.
# The right arm's axes (z x y x) differ from the left's (z y y x): two mirror-image arms
# can only make the same kind of motion, and their closure would be rank deficient.
name: two_arms_bar
description: two 4R arms holding a bar, with two pseudo joints per wrist
parameters:
  m_bar: {value: 1.0, unit: kg}
arms:
  - name: left
    base: {position: [0, 0.5, 0]}
    links:
      - {name: la1, joint: {type: revolute, axis: [0, 0, 1], actuated: true}, mass: 2.0,
         com: [0, 0, 0.15], inertia: {ixx: 0.02, iyy: 0.02, izz: 0.004}}
      - {name: la2, joint: {type: revolute, axis: [0, 1, 0], actuated: true}, offset: [0, 0, 0.3],
         mass: 1.5, com: [0.12, 0, 0], inertia: {ixx: 0.002, iyy: 0.01, izz: 0.01}}
      - {name: la3, joint: {type: revolute, axis: [0, 1, 0], actuated: true}, offset: [0.25, 0, 0],
         mass: 1.0, com: [0.07, -0.1, 0], inertia: {ixx: 0.004, iyy: 0.002, izz: 0.005}}
      - {name: lp1, joint: {type: pseudo, axis: [0, 1, 0]}, offset: [0.1, -0.2, -0.2], mass: 0}
      - {name: lp2, joint: {type: pseudo, axis: [0, 0, 1]}, mass: 0}
      - {name: la4, joint: {type: revolute, axis: [1, 0, 0], actuated: true},
         mass: 0.5, com: [0, 0, 0], inertia: {ixx: 0.0005, iyy: 0.0005, izz: 0.0005}}
  - name: right
    base: {position: [0, -0.5, 0]}
    links:
      - {name: ra1, joint: {type: revolute, axis: [0, 0, 1], actuated: true}, mass: 2.0,
         com: [0, 0, 0.15], inertia: {ixx: 0.02, iyy: 0.02, izz: 0.004}}
      - {name: ra2, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, 0, 0.3],
         mass: 1.5, com: [0.12, 0, 0], inertia: {ixx: 0.002, iyy: 0.01, izz: 0.01}}
      - {name: ra3, joint: {type: revolute, axis: [0, 1, 0], actuated: true}, offset: [0.25, 0, 0],
         mass: 1.0, com: [0.07, 0.1, 0], inertia: {ixx: 0.004, iyy: 0.002, izz: 0.005}}
      - {name: rp1, joint: {type: pseudo, axis: [0, 1, 0]}, offset: [0.1, 0.2, -0.2], mass: 0}
      - {name: rp2, joint: {type: pseudo, axis: [0, 0, 1]}, mass: 0}
      - {name: ra4, joint: {type: revolute, axis: [1, 0, 0], actuated: true},
         mass: 0.5, com: [0, 0, 0], inertia: {ixx: 0.0005, iyy: 0.0005, izz: 0.0005}}
loads:
  - name: bar
    mass: m_bar
    inertia: {ixx: 0.03, iyy: 0.0002, izz: 0.03}
    grasps:
      - {arm: left, position: [0, 0.3, 0]}
      - {arm: right, position: [0, -0.3, 0]}
