description: the 7-link arm swinging down from a bent pose, shoulder held by a constant torque
duration: 1.0
initial:
  q: {link2: 0.8, link4: -0.5}
inputs:
  tau_link2: 5.0
