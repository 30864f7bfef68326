# A branching tree: two arms whose bases sit on the chest link of a 2-DOF torso.
# Their inertia couples into the torso joints (M is no longer block diagonal per arm).
name: torso_two_arms
description: a 2-DOF torso carrying two 2-DOF arms (arm bases on the torso's top link)
arms:
  - name: torso
    links:
      - {name: waist, joint: {type: revolute, axis: [0, 0, 1], actuated: true}, mass: 5.0,
         com: [0, 0, 0.2], inertia: {ixx: 0.1, iyy: 0.1, izz: 0.02}}
      - {name: chest, joint: {type: revolute, axis: [0, 1, 0], actuated: true}, offset: [0, 0, 0.4],
         mass: 4.0, com: [0, 0, 0.15], inertia: {ixx: 0.06, iyy: 0.05, izz: 0.03}}
  - name: left_arm
    base: {body: chest, position: [0, 0.2, 0.3], rpy: [0.3, 0, 0]}
    links:
      - {name: l_shoulder, joint: {type: revolute, axis: [0, 1, 0], actuated: true}, mass: 1.5,
         com: [0, 0, -0.15], inertia: {ixx: 0.012, iyy: 0.012, izz: 0.002}}
      - {name: l_elbow, joint: {type: revolute, axis: [0, 1, 0], actuated: true}, offset: [0, 0, -0.3],
         mass: 1.0, com: [0, 0, -0.12], inertia: {ixx: 0.006, iyy: 0.006, izz: 0.001}}
  - name: right_arm
    base: {body: chest, position: [0, -0.2, 0.3], rpy: [-0.3, 0, 0]}
    links:
      - {name: r_shoulder, joint: {type: spherical, actuated: true, damping: 0.1}, mass: 1.5,
         com: [0, 0, -0.15], inertia: {ixx: 0.012, iyy: 0.012, izz: 0.002}}
      - {name: r_elbow, joint: {type: prismatic, axis: [0, 0, 1], actuated: true}, offset: [0, 0, -0.3],
         mass: 1.0, com: [0, 0, -0.12], inertia: {ixx: 0.006, iyy: 0.006, izz: 0.001}}
