name: rev_axis
arms:
  - name: a
    links:
      - {name: a1, joint: {type: revolute, axis: [0, 0, 1], actuated: true}, mass: 1.0, com: [0.1, 0, 0], inertia: {ixx: 0.01, iyy: 0.01, izz: 0.01}}
      - {name: a2, joint: {type: revolute, axis: [1, 0, 0]}, offset: [0.3,0,0], mass: 1.0, com: [0.2, 0, 0]}
