name: sprung_five_bar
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
    mass: 0.1
    inertia: {ixx: 0.0001, iyy: 0.0001, izz: 0.0001}
    grasps:
      - {arm: left}
      - {arm: right, rpy: [0, 0, 2.386751]}
forces:
  - {name: lift, type: spring, from: {point: [0.2, 0.8, 0]}, to: {body: pin_body}, stiffness: 40, free_length: 0.2}
  - {name: knee, type: spring_damper, from: {body: left_upper, point: [0.15, 0, 0]}, to: {body: right_lower, point: [0.1, 0, 0]}, stiffness: 20, cubic_stiffness: 50, free_length: 0.3, damping: 0.5}
  - {name: push, type: force, at: {body: left_lower, point: [0.2, 0, 0]}, direction: [0, 1, 0], input: true}
  - {name: wind, type: force, at: {body: right_upper, point: [0.1, 0, 0]}, direction: [1, 0, 0], frame: world, magnitude: 0.5}
