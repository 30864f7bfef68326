# A 7-DOF revolute arm (KUKA-like axis pattern) on a fixed base.
# Used by README.md's quick start and by tests/test_examples.py.
name: seven_link_arm
description: 7-link revolute arm, z-y-z-y-z-y-z axes, fixed base at the world origin
gravity: [0, 0, -9.81]
parameters:
  m_link: {value: 2.0, unit: kg, description: mass of each of links 1-6}
  m_tool: {value: 0.8, unit: kg, description: mass of link 7 with its tool}
  l: {value: 0.3, unit: m, description: distance between consecutive joints}
arms:
  - name: arm
    base: {position: [0, 0, 0.1]}
    links:
      - name: link1
        joint: {type: revolute, axis: [0, 0, 1], actuated: true, damping: 0.5}
        mass: m_link
        com: [0, 0, l/2]
        inertia: {ixx: 0.02, iyy: 0.02, izz: 0.004}
      - name: link2
        joint: {type: revolute, axis: [0, 1, 0], actuated: true, damping: 0.5}
        offset: [0, 0, l]
        mass: m_link
        com: [0, 0, l/2]
        inertia: {ixx: 0.02, iyy: 0.02, izz: 0.004}
      - name: link3
        joint: {type: revolute, axis: [0, 0, 1], actuated: true, damping: 0.5}
        offset: [0, 0, l]
        mass: m_link
        com: [0, 0, l/2]
        inertia: {ixx: 0.02, iyy: 0.02, izz: 0.004}
      - name: link4
        joint: {type: revolute, axis: [0, 1, 0], actuated: true, damping: 0.5}
        offset: [0, 0, l]
        mass: m_link
        com: [0, 0, l/2]
        inertia: {ixx: 0.02, iyy: 0.02, izz: 0.004}
      - name: link5
        joint: {type: revolute, axis: [0, 0, 1], actuated: true, damping: 0.5}
        offset: [0, 0, l]
        mass: m_link
        com: [0, 0, l/2]
        inertia: {ixx: 0.02, iyy: 0.02, izz: 0.004}
      - name: link6
        joint: {type: revolute, axis: [0, 1, 0], actuated: true, damping: 0.5}
        offset: [0, 0, l]
        mass: m_link
        com: [0, 0, l/2]
        inertia: {ixx: 0.02, iyy: 0.02, izz: 0.004}
      - name: link7
        joint: {type: revolute, axis: [0, 0, 1], actuated: true, damping: 0.5}
        offset: [0, 0, l]
        mass: m_tool
        com: [0, 0.01, 0.05]
        inertia: {ixx: 0.003, iyy: 0.003, izz: 0.002, ixy: 0.0002}
    tip: {position: [0, 0, 0.12]}
