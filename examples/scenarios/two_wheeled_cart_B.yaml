# Scenario B of the two-wheeled cart: at rest, body pitched 0.3 rad, no input; the body
# swings under the axle (h = 0.2 < r) and the total energy must stay constant.
description: cart, h = 0.2, pitch 0.3 rad, no input, 1 s (energy conserved)
duration: 1.0
output_step: 0.01
rtol: 1e-11
atol: 1e-11
parameters: {h: 0.2}
initial:
  q: {hub_left: -0.3, hub_right: -0.3, left_contact_y: 0.3, right_contact_y: -0.3}
