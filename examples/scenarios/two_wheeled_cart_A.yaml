# Scenario A of the two-wheeled cart (docs/two_wheeled_cart.md): at rest, axle midpoint at
# (0, 0, r), heading +x, body pitched 0.1 rad forward; constant wheel torques.
# Body pitch = wheel spin - hub angle (the hub joint turns the body about -y), so a pitch
# of 0.1 rad with the wheels at zero spin is hub = -0.1. Contacts at y = +-d = +-0.3.
description: cart, h = 0.2, pitch 0.1 rad, tau = (0.5, 0.2) N m for 1.5 s
duration: 1.5
output_step: 0.01
rtol: 1e-10
atol: 1e-10
parameters: {h: 0.2}
initial:
  q: {hub_left: -0.1, hub_right: -0.1, left_contact_y: 0.3, right_contact_y: -0.3}
inputs:
  tau_hub_left: 0.5
  tau_hub_right: 0.2
