# V1 settle (specs/four_wheel_vehicle.md): released at rest 0.02 m above its static
# height on flat ground, no input, 3 s. The static state has every tire compressed by
# its load (front 0.018966 m, rear 0.014413 m; docs/four_wheel_vehicle.md) and the
# suspension arms horizontal; lifting the whole vehicle by 0.02 m leaves all four tires
# just off the ground at release.
description: V1 settle, dropped from 0.02 m above the static height
duration: 3.0
output_step: 0.005
rtol: 1.0e-8
atol: 1.0e-8
initial:
  q: {tire_z_fl: 0.001034, tire_z_fr: 0.001034, tire_z_rl: 0.005587, tire_z_rr: 0.005587,
      fl_contact_x: 1.1, fl_contact_y: 0.75, fr_contact_x: 1.1, fr_contact_y: -0.75,
      rl_contact_x: -1.5, rl_contact_y: 0.75, rr_contact_x: -1.5, rr_contact_y: -0.75}
