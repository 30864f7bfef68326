name: oneload
arms:
  - name: a
    links:
      - {name: a1, joint: {type: revolute, axis: [0, 0, 1], actuated: true}, mass: 1.0, com: [0.1, 0, 0], inertia: {ixx: 0.01, iyy: 0.01, izz: 0.01}}
    tip: {position: [0.3, 0, 0]}
loads:
  - name: box
    mass: 1
    grasps:
      - {arm: a}
forces:
  - {name: f, type: force, at: {body: box}, direction: [0,1,0], magnitude: 2, frame: world}
