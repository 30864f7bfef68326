# Scenario C of the two-wheeled cart: h = 0 (the body's centre of mass on the axle: a rod),
# upright at rest, wheel torques 1.0 sin(2t) and 1.0 cos(2t) N m for 3 s.
description: cart, h = 0, sinusoidal wheel torques, 3 s
duration: 3.0
output_step: 0.01
rtol: 1e-10
atol: 1e-10
parameters: {h: 0.0}
initial:
  q: {left_contact_y: 0.3, right_contact_y: -0.3}
inputs:
  tau_hub_left: "1.0*sin(2*t)"
  tau_hub_right: "1.0*cos(2*t)"
