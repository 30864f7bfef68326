# V1 settle (specs/four_wheel_vehicle.md) on examples/four_wheel_vehicle_wishbone.yaml:
# released at rest 0.02 m above its static height, flat ground, no input, 3 s. The static
# state has every tire compressed by its load (front 3788.17 N: 0.018941 m, rear
# 2882.63 N: 0.014413 m) and the wishbones horizontal; lifting the whole vehicle by 0.02 m
# leaves all four tires just off the ground at release.
description: V1 settle (wishbone vehicle), dropped from 0.02 m above the static height
duration: 3.0
output_step: 0.005
rtol: 1.0e-8
atol: 1.0e-8
initial:
  q: {tire_z_fl: 0.001059, tire_z_fr: 0.001059, tire_z_rl: 0.005587, tire_z_rr: 0.005587,
      fl_contact_x: 1.1, fl_contact_y: 0.75, fr_contact_x: 1.1, fr_contact_y: -0.75,
      rl_contact_x: -1.5, rl_contact_y: 0.75, rr_contact_x: -1.5, rr_contact_y: -0.75}
outputs:                    # besides the model's own outputs LTR, delta (mean front road-wheel angle), ...
  speed: "0.3 * (wheel_rl_spin_d + wheel_rr_spin_d) / 2"   # rear wheels' rolling speed r s (m/s)
  roll: load0_roll                                          # chassis roll angle (rad)
plots:
  - [fl_normal, fr_normal, rl_normal, rr_normal]
  - [LTR]
  - [roll]
  - {x: load0_x, y: [load0_y]}
