# Two Franka Emika Panda arms read from their URDF (examples/urdf/panda.urdf), facing each
# other across the y axis, holding a 2 kg box with rigid grasps at their hand TCP frames
# (panda_hand_tcp): 14 joint DOF, 6 closure constraints of full rank, so 8 DOF remain.
# The hand's fixed links are merged into panda_link7 and the fingers are locked at zero
# (docs/topology.md, URDF arms). At q = 0 a Panda stands upright with its TCP 0.8226 m
# above the base and 0.088 m in front of it, pointing down: the TCPs are then 0.724 m
# apart. The grasps are 0.6 m apart, so the loops close with both arms bent (q = 0 itself
# is a singular pose of the Panda, where no partition of the closure is regular).
name: two_pandas_box
description: two Panda arms (URDF) holding a 2 kg box with rigid grasps (closed chain)
parameters:
  m_box: {value: 2.0, unit: kg, description: mass of the held box}
arms:
  - name: left
    urdf: urdf/panda.urdf
    root: panda_link0
    tip: panda_hand_tcp
    prefix: left_
    base: {position: [0, 0.45, 0], rpy: [0, 0, -pi/2]}
  - name: right
    urdf: urdf/panda.urdf
    root: panda_link0
    tip: panda_hand_tcp
    prefix: right_
    base: {position: [0, -0.45, 0], rpy: [0, 0, pi/2]}
loads:
  - name: box
    mass: m_box
    com: [0, 0, 0]
    inertia: {ixx: 0.094, iyy: 0.0133, izz: 0.094}   # a 0.72 x 0.2 x 0.2 m box, long along y
    grasps:
      - {arm: left, position: [0, 0.3, 0], rpy: [pi, 0, -pi/4]}
      - {arm: right, position: [0, -0.3, 0], rpy: [pi, 0, 3*pi/4]}
