# Three 6-DOF revolute arms (the two_arms_box arm, turned about z by 0, 120 and 240
# degrees) rigidly holding a free 3 kg load at their centre: 18 joint DOF, 12 closure
# rows of full rank, 6 DOF remain (the load's). A benchmark system of issue 6.
name: three_arms_load
description: three 6R arms holding a free load (closed chain, two loops)
arms:
  - name: a
    base: {position: [-0.000000, 0.600000, 0], rpy: [0, 0, 0.0000000]}
    links:
      - {name: a1, joint: {type: revolute, axis: [0, 0, 1], actuated: true},
         mass: 3.0, com: [0, 0, 0.2], inertia: {ixx: 0.05, iyy: 0.05, izz: 0.01}}
      - {name: a2, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, 0, 0.4],
         mass: 2.0, com: [0, -0.15, 0], inertia: {ixx: 0.002, iyy: 0.02, izz: 0.02}}
      - {name: a3, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, -0.3, 0],
         mass: 1.0, com: [0, -0.05, 0], inertia: {ixx: 0.001, iyy: 0.004, izz: 0.004}}
      - {name: a4, joint: {type: revolute, axis: [0, 1, 0], actuated: true}, offset: [0, -0.1, 0],
         mass: 0.5, com: [0, -0.02, 0], inertia: {ixx: 0.0005, iyy: 0.0005, izz: 0.0005}}
      - {name: a5, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, -0.05, 0.02],
         mass: 0.4, com: [0, 0, 0], inertia: {ixx: 0.0004, iyy: 0.0004, izz: 0.0004}}
      - {name: a6, joint: {type: revolute, axis: [0, 0, 1], actuated: true}, offset: [0, 0, -0.02],
         mass: 0.3, com: [0, 0, 0], inertia: {ixx: 0.0003, iyy: 0.0003, izz: 0.0003}}
  - name: b
    base: {position: [-0.519615, -0.300000, 0], rpy: [0, 0, 2.0943951]}
    links:
      - {name: b1, joint: {type: revolute, axis: [0, 0, 1], actuated: true},
         mass: 3.0, com: [0, 0, 0.2], inertia: {ixx: 0.05, iyy: 0.05, izz: 0.01}}
      - {name: b2, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, 0, 0.4],
         mass: 2.0, com: [0, -0.15, 0], inertia: {ixx: 0.002, iyy: 0.02, izz: 0.02}}
      - {name: b3, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, -0.3, 0],
         mass: 1.0, com: [0, -0.05, 0], inertia: {ixx: 0.001, iyy: 0.004, izz: 0.004}}
      - {name: b4, joint: {type: revolute, axis: [0, 1, 0], actuated: true}, offset: [0, -0.1, 0],
         mass: 0.5, com: [0, -0.02, 0], inertia: {ixx: 0.0005, iyy: 0.0005, izz: 0.0005}}
      - {name: b5, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, -0.05, 0.02],
         mass: 0.4, com: [0, 0, 0], inertia: {ixx: 0.0004, iyy: 0.0004, izz: 0.0004}}
      - {name: b6, joint: {type: revolute, axis: [0, 0, 1], actuated: true}, offset: [0, 0, -0.02],
         mass: 0.3, com: [0, 0, 0], inertia: {ixx: 0.0003, iyy: 0.0003, izz: 0.0003}}
  - name: c
    base: {position: [0.519615, -0.300000, 0], rpy: [0, 0, 4.1887902]}
    links:
      - {name: c1, joint: {type: revolute, axis: [0, 0, 1], actuated: true},
         mass: 3.0, com: [0, 0, 0.2], inertia: {ixx: 0.05, iyy: 0.05, izz: 0.01}}
      - {name: c2, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, 0, 0.4],
         mass: 2.0, com: [0, -0.15, 0], inertia: {ixx: 0.002, iyy: 0.02, izz: 0.02}}
      - {name: c3, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, -0.3, 0],
         mass: 1.0, com: [0, -0.05, 0], inertia: {ixx: 0.001, iyy: 0.004, izz: 0.004}}
      - {name: c4, joint: {type: revolute, axis: [0, 1, 0], actuated: true}, offset: [0, -0.1, 0],
         mass: 0.5, com: [0, -0.02, 0], inertia: {ixx: 0.0005, iyy: 0.0005, izz: 0.0005}}
      - {name: c5, joint: {type: revolute, axis: [1, 0, 0], actuated: true}, offset: [0, -0.05, 0.02],
         mass: 0.4, com: [0, 0, 0], inertia: {ixx: 0.0004, iyy: 0.0004, izz: 0.0004}}
      - {name: c6, joint: {type: revolute, axis: [0, 0, 1], actuated: true}, offset: [0, 0, -0.02],
         mass: 0.3, com: [0, 0, 0], inertia: {ixx: 0.0003, iyy: 0.0003, izz: 0.0003}}
loads:
  - name: load
    mass: 3.0
    inertia: {ixx: 0.02, iyy: 0.02, izz: 0.03}
    grasps:
      - {arm: a, position: [-0.000000, 0.150000, 0], rpy: [0, 0, 0.0000000]}
      - {arm: b, position: [-0.129904, -0.075000, 0], rpy: [0, 0, 2.0943951]}
      - {arm: c, position: [0.129904, -0.075000, 0], rpy: [0, 0, 4.1887902]}
