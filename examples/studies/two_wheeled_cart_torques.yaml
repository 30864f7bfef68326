# Cart study (docs/sweeps.md): scenario A of the two-wheeled cart
# (examples/scenarios/two_wheeled_cart_A.yaml: released pitched 0.1 rad forward) under
# constant wheel torques over a 6 x 6 grid, and the body's centre-of-mass height h as a
# third variable at two values: 72 cases, about a second each.
#   soagen sweep examples/two_wheeled_cart.yaml --scenario examples/scenarios/two_wheeled_cart_A.yaml \
#     --study examples/studies/two_wheeled_cart_torques.yaml --out out/cart_torques
description: cart released pitched 0.1 rad, constant wheel torques, 1.5 s
variables:
  left: {from: 0.0, to: 1.0, count: 6}      # N m, tau_hub_left
  right: {from: 0.0, to: 1.0, count: 6}     # N m, tau_hub_right
  h: {values: [0.2, 0.3]}                   # m, the body's centre of mass above the axle
set:
  parameters: {h: h}
  inputs:
    tau_hub_left: left
    tau_hub_right: right
metrics:
  # the axle's heading from the two contact points (rad; 0 at the start, + turning left):
  # the body's Euler yaw is no heading once the uncontrolled body has tipped past 90 deg
  heading: {final: "atan2(right_contact_x - left_contact_x, left_contact_y - right_contact_y)"}
  max_pitch: {max_abs: "wheel_left_spin - hub_left"}          # rad, the body's pitch
  tipped: {first_above: "(wheel_left_spin - hub_left)**2", value: 1.0}  # s, |pitch| > 1 rad
  distance: {final: "sqrt(((left_contact_x + right_contact_x) / 2)**2 + ((left_contact_y + right_contact_y) / 2)**2)"}
  min_normal: {min: [left_normal, right_normal]}     # N, the smaller wheel load
  final_energy: {final: E_total}                     # J at the end
trajectories: [0, 35]
plots:
  - {heatmap: heading, x: left, y: right, contour: 0.0}
  - {heatmap: tipped, x: left, y: right}
