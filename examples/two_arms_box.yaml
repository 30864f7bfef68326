# Two 6-DOF revolute arms facing each other, rigidly holding a box between their tips:
# 12 joint DOF, 6 closure constraints of full rank, so 6 DOF remain.
name: two_arms_box
description: two 6R arms holding a 2 kg box (closed chain, full-rank closure)
parameters:
  m_box: {value: 2.0, unit: kg, description: mass of the held box}
arms:
  - name: left
    base: {position: [0, 0.6, 0]}
    links:
      - {name: l1, joint: {type: revolute, axis: [0, 0, 1], actuated: true}, mass: 3.0,
         com: [0, 0, 0.2], inertia: {ixx: 0.05, iyy: 0.05, izz: 0.01}}
      - {name: l2, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, 0, 0.4],
         mass: 2.0, com: [0, -0.15, 0], inertia: {ixx: 0.002, iyy: 0.02, izz: 0.02}}
      - {name: l3, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, -0.3, 0],
         mass: 1.0, com: [0, -0.05, 0], inertia: {ixx: 0.001, iyy: 0.004, izz: 0.004}}
      - {name: l4, joint: {type: revolute, axis: [0, 1, 0], actuated: true}, offset: [0, -0.1, 0],
         mass: 0.5, com: [0, -0.02, 0], inertia: {ixx: 0.0005, iyy: 0.0005, izz: 0.0005}}
      - {name: l5, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, -0.05, 0.02],
         mass: 0.4, com: [0, 0, 0], inertia: {ixx: 0.0004, iyy: 0.0004, izz: 0.0004}}
      - {name: l6, joint: {type: revolute, axis: [0, 0, 1], actuated: true}, offset: [0, 0, -0.02],
         mass: 0.3, com: [0, 0, 0], inertia: {ixx: 0.0003, iyy: 0.0003, izz: 0.0003}}
  - name: right
    base: {position: [0, -0.6, 0]}
    links:
      - {name: r1, joint: {type: revolute, axis: [0, 0, 1], actuated: true}, mass: 3.0,
         com: [0, 0, 0.2], inertia: {ixx: 0.05, iyy: 0.05, izz: 0.01}}
      - {name: r2, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, 0, 0.4],
         mass: 2.0, com: [0, 0.15, 0], inertia: {ixx: 0.002, iyy: 0.02, izz: 0.02}}
      - {name: r3, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, 0.3, 0],
         mass: 1.0, com: [0, 0.05, 0], inertia: {ixx: 0.001, iyy: 0.004, izz: 0.004}}
      - {name: r4, joint: {type: revolute, axis: [0, 1, 0], actuated: true}, offset: [0, 0.1, 0],
         mass: 0.5, com: [0, 0.02, 0], inertia: {ixx: 0.0005, iyy: 0.0005, izz: 0.0005}}
      - {name: r5, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, 0.05, 0.02],
         mass: 0.4, com: [0, 0, 0], inertia: {ixx: 0.0004, iyy: 0.0004, izz: 0.0004}}
      - {name: r6, joint: {type: revolute, axis: [0, 0, 1], actuated: true}, offset: [0, 0, -0.02],
         mass: 0.3, com: [0, 0, 0], inertia: {ixx: 0.0003, iyy: 0.0003, izz: 0.0003}}
loads:
  - name: box
    mass: m_box
    com: [0, 0, 0]
    inertia: {ixx: 0.01, iyy: 0.006, izz: 0.01}
    grasps:
      - {arm: left, position: [0, 0.15, 0]}
      - {arm: right, position: [0, -0.15, 0]}
