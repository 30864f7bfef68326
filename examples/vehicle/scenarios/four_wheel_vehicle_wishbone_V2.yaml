# V2 bumps (specs/four_wheel_vehicle.md) on the wishbone vehicle: 10 m/s straight ahead on
# z = 0.02 sin(2 pi x / 5) (parameter bump), the rear drive holding the speed (30 N m
# against the rolling resistance plus 50 N m per rad/s of spin error), the steering held
# by the spec's servo with d_ref = 0 (a rack force, see V3), 5 s. Starts from the static
# state at speed, each tire's deflection shifted by the terrain height under it.
description: V2 bumps at 10 m/s (wishbone vehicle)
duration: 5.0
output_step: 0.005
rtol: 1.0e-8
atol: 1.0e-8
parameters: {bump: 0.02}
initial:
  q: {tire_z_fl: 0.000705, tire_z_fr: 0.000705, tire_z_rl: -0.033434, tire_z_rr: -0.033434,
      fl_contact_x: 1.1, fl_contact_y: 0.75, fr_contact_x: 1.1, fr_contact_y: -0.75,
      rl_contact_x: -1.5, rl_contact_y: 0.75, rr_contact_x: -1.5, rr_contact_y: -0.75}
  qd: {wheel_fl_spin: 33.3333, wheel_fr_spin: 33.3333, wheel_rl_spin: 33.3333, wheel_rr_spin: 33.3333,
       drive_fl: 33.3333, drive_fr: 33.3333, drive_rl: 33.3333, drive_rr: 33.3333}
inputs:
  tau_rack: "(2000*(0 + (lower_ball_fl_1 + lower_ball_fr_1)/2) + 100*(lower_ball_fl_1_d + lower_ball_fr_1_d)/2)/0.15"
  tau_drive_rl: "30 + 50 * (33.3333 - wheel_rl_spin_d)"
  tau_drive_rr: "30 + 50 * (33.3333 - wheel_rr_spin_d)"
outputs:                    # besides the model's own outputs LTR, delta (mean front road-wheel angle), ...
  speed: "0.3 * (wheel_rl_spin_d + wheel_rr_spin_d) / 2"   # rear wheels' rolling speed r s (m/s)
  roll: load0_roll                                          # chassis roll angle (rad)
plots:
  - [fl_normal, fr_normal, rl_normal, rr_normal]
  - [LTR]
  - [roll]
  - [speed]
  - {x: load0_x, y: [load0_y]}
