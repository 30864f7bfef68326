name: pseudo_tip_load
arms:
  - name: a
    links:
      - {name: a1, joint: {type: revolute, axis: [0, 0, 1], actuated: true}, mass: 1.0, com: [0.1, 0, 0], inertia: {ixx: 0.01, iyy: 0.01, izz: 0.01}}
      - {name: p1, joint: {type: pseudo, axis: [0, 1, 0]}, offset: [0.3,0,0], mass: 0}
    tip: {position: [0.1, 0, 0]}
  - name: b
    base: {position: [0.4, 0, 0]}
    links:
      - {name: b1, joint: {type: revolute, axis: [0, 0, 1]}, mass: 1.0, com: [0.1, 0, 0], inertia: {ixx: 0.01, iyy: 0.01, izz: 0.01}}
loads:
  - name: box
    mass: 1
    inertia: {ixx: 0.01, iyy: 0.01, izz: 0.01}
    grasps:
      - {arm: a}
      - {arm: b, type: ball}
