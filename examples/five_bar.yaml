# Planar five-bar linkage: two 2-link arms whose tips are pinned together, built in 3-D
# with every revolute axis along z (the plane x-y is vertical: gravity along -y).
# The pin is the third joint of arm "right"; the tips are then welded to a massless pin
# body. Of the 6 closure rows only the 3 in-plane ones are independent (the out-of-plane
# rows are identically zero, a redundancy soagen detects), so 5 - 3 = 2 DOF remain.
name: five_bar
description: planar five-bar, two 2R arms pinned at their tips (redundant closure rows)
gravity: [0, -9.81, 0]
arms:
  - name: left
    base: {rpy: [0, 0, 1.836876]}
    links:
      - {name: left_upper, joint: {type: revolute, axis: [0, 0, 1], actuated: true},
         mass: 0.6, com: [0.15, 0, 0], inertia: {ixx: 0.0001, iyy: 0.0045, izz: 0.0045}}
      - {name: left_lower, joint: {type: revolute, axis: [0, 0, 1]}, offset: [0.3, 0, 0],
         rpy: [0, 0, -1.459455],
         mass: 0.4, com: [0.15, 0, 0], inertia: {ixx: 0.0001, iyy: 0.003, izz: 0.003}}
    tip: {position: [0.3, 0, 0]}
  - name: right
    base: {position: [0.4, 0, 0], rpy: [0, 0, 1.304716]}
    links:
      - {name: right_upper, joint: {type: revolute, axis: [0, 0, 1], actuated: true},
         mass: 0.6, com: [0.15, 0, 0], inertia: {ixx: 0.0001, iyy: 0.0045, izz: 0.0045}}
      - {name: right_lower, joint: {type: revolute, axis: [0, 0, 1]}, offset: [0.3, 0, 0],
         rpy: [0, 0, 1.459455],
         mass: 0.4, com: [0.15, 0, 0], inertia: {ixx: 0.0001, iyy: 0.003, izz: 0.003}}
      - {name: pin, joint: {type: revolute, axis: [0, 0, 1]}, offset: [0.3, 0, 0],
         mass: 0.05, inertia: {ixx: 0.00001, iyy: 0.00001, izz: 0.00001}}
loads:
  - name: pin_body
    mass: 0
    grasps:
      - {arm: left}
      - {arm: right, rpy: [0, 0, 2.386751]}
