# A planar double pendulum with a spring at the shoulder: small enough for the SymPy
# back end (soagen generate --backend sympy writes its equations as LaTeX and text).
name: double_pendulum
gravity: [0, 0, -g]
parameters:
  g: {value: 9.81, unit: m/s^2}
  m1: {value: 1.0, unit: kg}
  m2: {value: 0.5, unit: kg}
  l1: {value: 0.4, unit: m}
  k: {value: 2.0, unit: N m/rad, description: shoulder spring rate}
arms:
  - name: pendulum
    links:
      - name: upper
        joint: {type: revolute, axis: [0, 1, 0], actuated: true, stiffness: k}
        mass: m1
        com: [0, 0, -l1/2]
        inertia: {ixx: m1*l1**2/12, iyy: m1*l1**2/12, izz: 0}
      - name: lower
        joint: {type: revolute, axis: [0, 1, 0]}
        offset: [0, 0, -l1]
        mass: m2
        com: [0, 0, -0.15]
    tip: {position: [0, 0, -0.3]}
