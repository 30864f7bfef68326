# A three-legged parallel platform (3-RPS): each leg a revolute joint at the base
# (axis tangential), an actuated prismatic joint along the leg and a spherical joint at
# the platform. The platform is held by the three leg tips: 15 joint DOF, 12 closure rows
# of full rank, 3 DOF (heave, roll, pitch).
name: three_leg_platform
description: 3-RPS parallel platform, three legs holding one platform
independent: [a_upper, b_upper, c_upper]   # the actuated leg lengths
parameters:
  m_platform: {value: 3.0, unit: kg}
arms:
  - name: leg_a
    base: {position: [0.400000, 0.000000, 0], rpy: [0, 0, 0.000000]}
    links:
      - {name: a_lower, joint: {type: revolute, axis: [0, 1, 0]}, rpy: [0, -0.380506, 0],
         mass: 1.0, com: [0, 0, 0.15], inertia: {ixx: 0.008, iyy: 0.008, izz: 0.0005}}
      - {name: a_upper, joint: {type: prismatic, axis: [0, 0, 1], actuated: true, damping: 5},
         mass: 0.5, com: [0, 0, 0.35], inertia: {ixx: 0.003, iyy: 0.003, izz: 0.0002}}
      - {name: a_ball, joint: {type: spherical, sequence: zxy}, offset: [0, 0, 0.538516],
         mass: 0.1, inertia: {ixx: 0.00005, iyy: 0.00005, izz: 0.00005}}
  - name: leg_b
    base: {position: [-0.200000, 0.346410, 0], rpy: [0, 0, 2.094395]}
    links:
      - {name: b_lower, joint: {type: revolute, axis: [0, 1, 0]}, rpy: [0, -0.380506, 0],
         mass: 1.0, com: [0, 0, 0.15], inertia: {ixx: 0.008, iyy: 0.008, izz: 0.0005}}
      - {name: b_upper, joint: {type: prismatic, axis: [0, 0, 1], actuated: true, damping: 5},
         mass: 0.5, com: [0, 0, 0.35], inertia: {ixx: 0.003, iyy: 0.003, izz: 0.0002}}
      - {name: b_ball, joint: {type: spherical, sequence: zxy}, offset: [0, 0, 0.538516],
         mass: 0.1, inertia: {ixx: 0.00005, iyy: 0.00005, izz: 0.00005}}
  - name: leg_c
    base: {position: [-0.200000, -0.346410, 0], rpy: [0, 0, 4.188790]}
    links:
      - {name: c_lower, joint: {type: revolute, axis: [0, 1, 0]}, rpy: [0, -0.380506, 0],
         mass: 1.0, com: [0, 0, 0.15], inertia: {ixx: 0.008, iyy: 0.008, izz: 0.0005}}
      - {name: c_upper, joint: {type: prismatic, axis: [0, 0, 1], actuated: true, damping: 5},
         mass: 0.5, com: [0, 0, 0.35], inertia: {ixx: 0.003, iyy: 0.003, izz: 0.0002}}
      - {name: c_ball, joint: {type: spherical, sequence: zxy}, offset: [0, 0, 0.538516],
         mass: 0.1, inertia: {ixx: 0.00005, iyy: 0.00005, izz: 0.00005}}
loads:
  - name: platform
    mass: m_platform
    inertia: {ixx: 0.03, iyy: 0.03, izz: 0.06}
    grasps:
      - {arm: leg_a, position: [0.200000, 0.000000, 0], rpy: [0, -0.380506, 0.000000]}
      - {arm: leg_b, position: [-0.100000, 0.173205, 0], rpy: [0, -0.380506, 2.094395]}
      - {arm: leg_c, position: [-0.100000, -0.173205, 0], rpy: [0, -0.380506, 4.188790]}
