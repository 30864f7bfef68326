# Two 6R arms holding the box (examples/two_arms_box.yaml, docs/animation.md): every
# joint a PD servo (200 N m/rad, 10 N m s/rad) about a reference that swings both
# shoulders (l2, r2) down and up together, 0.3 sin(2 t) rad, and turns both bases (l1, r1)
# by 0.2 sin(3 t) rad. The references are not consistent with the closure (the tips
# would move apart): the servos squeeze the box (up to 420 N at 0.04 s), then pull on it
# (up to 2 kN), while the closed chain moves as a compromise; the grasp wrenches show it.
# Starts at rest at q = 0 (the arms straight and level, the box between the tips), 2 s
# under gravity.
description: two arms swinging, squeezing and pulling the box, 2 s
duration: 2.0
output_step: 0.01
inputs:
  tau_l1: "-200*(l1 - 0.2*sin(3*t)) - 10*l1_d"
  tau_l2: "-200*(l2 - 0.3*sin(2*t)) - 10*l2_d"
  tau_l3: "-200*l3 - 10*l3_d"
  tau_l4: "-200*l4 - 10*l4_d"
  tau_l5: "-200*l5 - 10*l5_d"
  tau_l6: "-200*l6 - 10*l6_d"
  tau_r1: "-200*(r1 - 0.2*sin(3*t)) - 10*r1_d"
  tau_r2: "-200*(r2 + 0.3*sin(2*t)) - 10*r2_d"
  tau_r3: "-200*r3 - 10*r3_d"
  tau_r4: "-200*r4 - 10*r4_d"
  tau_r5: "-200*r5 - 10*r5_d"
  tau_r6: "-200*r6 - 10*r6_d"
plots:
  - [grasp0_fy, grasp1_fy]
  - [load0_x, load0_y, load0_z]
  - [l1, l2, r1, r2]
  - [E_total]
