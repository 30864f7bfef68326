# V4 fishhook (specs/four_wheel_vehicle.md) on the wishbone vehicle: 20 m/s; d_ref ramps
# from 0 to 0.12 rad in 0.5 s, then to -0.12 rad in 1 s, and holds; the servo as in V3
# (a rack force); the rear drive holds the speed (equal torques from the mean rear spin, as in V3);
# 4 s. The output of interest: the LTR,
# any wheel lift-off (the report lists each wheel's time off the ground), and whether the
# car rolls over or slides.
description: V4 fishhook at 20 m/s (wishbone vehicle)
duration: 4.0
output_step: 0.005
rtol: 1.0e-8
atol: 1.0e-8
stop: "wheel_fl_camber**2 + wheel_fr_camber**2 - 2.0"   # front wheels tipped ~1 rad: rolled over
initial:
  q: {tire_z_fl: -0.018941, tire_z_fr: -0.018941, tire_z_rl: -0.014413, tire_z_rr: -0.014413,
      fl_contact_x: 1.1, fl_contact_y: 0.75, fr_contact_x: 1.1, fr_contact_y: -0.75,
      rl_contact_x: -1.5, rl_contact_y: 0.75, rr_contact_x: -1.5, rr_contact_y: -0.75}
  qd: {wheel_fl_spin: 66.6667, wheel_fr_spin: 66.6667, wheel_rl_spin: 66.6667, wheel_rr_spin: 66.6667,
       drive_fl: 66.6667, drive_fr: 66.6667, drive_rl: 66.6667, drive_rr: 66.6667}
inputs:
  tau_rack: "(2000*(if_positive(t - 1.5, -0.12, if_positive(t - 0.5, 0.12 - 0.24*(t - 0.5), 0.24*t)) + (lower_ball_fl_1 + lower_ball_fr_1)/2) + 100*(lower_ball_fl_1_d + lower_ball_fr_1_d)/2)/0.15"
  tau_drive_rl: "30 + 100 * (66.6667 - (wheel_rl_spin_d + wheel_rr_spin_d) / 2)"   # an open differential: equal torques
  tau_drive_rr: "30 + 100 * (66.6667 - (wheel_rl_spin_d + wheel_rr_spin_d) / 2)"   # from the mean rear spin (P: 100 N m s)
outputs:                    # besides the model's own outputs LTR, delta (mean front road-wheel angle), ...
  speed: "0.3 * (wheel_rl_spin_d + wheel_rr_spin_d) / 2"   # rear wheels' rolling speed r s (m/s)
  roll: load0_roll                                          # chassis roll angle (rad)
  a_y: "(-sin(load0_yaw)*contact_total_x + cos(load0_yaw)*contact_total_y)/1360"   # m/s^2: tire forces / mass, across the heading
  d_ref: "if_positive(t - 1.5, -0.12, if_positive(t - 0.5, 0.12 - 0.24*(t - 0.5), 0.24*t))"
plots:
  - [fl_normal, fr_normal, rl_normal, rr_normal]
  - [LTR]
  - [roll]
  - [a_y]
  - [delta, d_ref]
  - [speed]
  - {x: load0_x, y: [load0_y]}
