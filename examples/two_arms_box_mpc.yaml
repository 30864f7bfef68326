# Two 6R arms holding a 2 kg box with bent elbows (the MPC example's closed chain):
# 12 joint DOF, 6 closure constraints of full rank, 6 DOF (the box's pose). Unlike
# two_arms_box.yaml, whose arms reach straight out to the box (q = 0 a singular assembly),
# each upper arm rises 0.2 m and each forearm falls 0.2 m towards the box, so at q = 0
# (an exact assembly: the box at [0, 0, 0.4], level) both arms are far from singular.
name: two_arms_box_mpc
description: two 6R arms holding a 2 kg box with bent elbows (closed chain, 6 DOF)
parameters:
  m_box: {value: 2.0, unit: kg, description: mass of the held box}
arms:
  - name: left
    base: {position: [0, 0.65, 0]}
    links:
      - {name: l1, joint: {type: revolute, axis: [0, 0, 1], actuated: true},
         mass: 3.0, com: [0, 0, 0.2], inertia: {ixx: 0.05, iyy: 0.05, izz: 0.01}}
      - {name: l2, joint: {type: revolute, axis: [1, 0, 0], actuated: true},
         offset: [0, 0, 0.4], mass: 2.0, com: [0, -0.125, 0.1],
         inertia: {ixx: 0.02, iyy: 0.01, izz: 0.01}}
      - {name: l3, joint: {type: revolute, axis: [1, 0, 0], actuated: true},
         offset: [0, -0.25, 0.2], mass: 1.0, com: [0, -0.1, -0.1],
         inertia: {ixx: 0.006, iyy: 0.003, izz: 0.003}}
      - {name: l4, joint: {type: revolute, axis: [0, 1, 0], actuated: true},
         offset: [0, -0.2, -0.2], mass: 0.5, com: [0, -0.02, 0],
         inertia: {ixx: 0.0005, iyy: 0.0005, izz: 0.0005}}
      - {name: l5, joint: {type: revolute, axis: [1, 0, 0], actuated: true},
         offset: [0, -0.05, 0.02], mass: 0.4, com: [0, 0, 0],
         inertia: {ixx: 0.0004, iyy: 0.0004, izz: 0.0004}}
      - {name: l6, joint: {type: revolute, axis: [0, 0, 1], actuated: true},
         offset: [0, 0, -0.02], mass: 0.3, com: [0, 0, 0],
         inertia: {ixx: 0.0003, iyy: 0.0003, izz: 0.0003}}
  - name: right
    base: {position: [0, -0.65, 0]}
    links:
      - {name: r1, joint: {type: revolute, axis: [0, 0, 1], actuated: true},
         mass: 3.0, com: [0, 0, 0.2], inertia: {ixx: 0.05, iyy: 0.05, izz: 0.01}}
      - {name: r2, joint: {type: revolute, axis: [1, 0, 0], actuated: true},
         offset: [0, 0, 0.4], mass: 2.0, com: [0, 0.125, 0.1],
         inertia: {ixx: 0.02, iyy: 0.01, izz: 0.01}}
      - {name: r3, joint: {type: revolute, axis: [1, 0, 0], actuated: true},
         offset: [0, 0.25, 0.2], mass: 1.0, com: [0, 0.1, -0.1],
         inertia: {ixx: 0.006, iyy: 0.003, izz: 0.003}}
      - {name: r4, joint: {type: revolute, axis: [0, 1, 0], actuated: true},
         offset: [0, 0.2, -0.2], mass: 0.5, com: [0, 0.02, 0],
         inertia: {ixx: 0.0005, iyy: 0.0005, izz: 0.0005}}
      - {name: r5, joint: {type: revolute, axis: [1, 0, 0], actuated: true},
         offset: [0, 0.05, 0.02], mass: 0.4, com: [0, 0, 0],
         inertia: {ixx: 0.0004, iyy: 0.0004, izz: 0.0004}}
      - {name: r6, joint: {type: revolute, axis: [0, 0, 1], actuated: true},
         offset: [0, 0, -0.02], mass: 0.3, com: [0, 0, 0],
         inertia: {ixx: 0.0003, iyy: 0.0003, izz: 0.0003}}
loads:
  - name: box
    mass: m_box
    com: [0, 0, 0]
    inertia: {ixx: 0.01, iyy: 0.006, izz: 0.01}
    grasps:
      - {arm: left, position: [0, 0.15, 0]}
      - {arm: right, position: [0, -0.15, 0]}
