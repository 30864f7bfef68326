# The five-bar released near its rest pose under gravity, with a sinusoidal torque on the
# left base joint for the first second.
description: five-bar drop with a torque pulse
duration: 2.0
output_step: 0.01
initial:
  q: {left_upper: 0.05}
inputs:
  tau_left_upper: {table: [[0, 0], [0.5, 0.3], [1.0, 0], [2.0, 0]]}
  tau_right_upper: "0.1*sin(6*t)"
