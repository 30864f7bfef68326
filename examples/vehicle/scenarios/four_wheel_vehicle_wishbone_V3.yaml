# V3 step steer (specs/four_wheel_vehicle.md) on the wishbone vehicle: 15 m/s on flat
# ground; the spec's servo tau = 2000 (d_ref - d) - 100 d' on d, the mean of the two front
# road-wheel angles (d = -(lower_ball_fl_1 + lower_ball_fr_1)/2, the model's output
# delta), acts as the rack force tau / l_steer (l_steer = 0.15 m); d_ref steps from 0 to
# 0.05 rad at t = 1 s (within 1 ms); the rear drive holds the speed as an open
# differential would: equal torques 30 + 100 (spin_ref - mean rear spin) N m on both
# wheels (separate speed controllers per wheel act as a locked differential and add a
# yaw moment against the turn: -133 N m in this turn); 4 s.
description: V3 step steer at 15 m/s (wishbone vehicle)
duration: 4.0
output_step: 0.005
rtol: 1.0e-8
atol: 1.0e-8
stop: "wheel_fl_camber**2 + wheel_fr_camber**2 - 2.0"   # front wheels tipped ~1 rad: rolled over
initial:
  q: {tire_z_fl: -0.018941, tire_z_fr: -0.018941, tire_z_rl: -0.014413, tire_z_rr: -0.014413,
      fl_contact_x: 1.1, fl_contact_y: 0.75, fr_contact_x: 1.1, fr_contact_y: -0.75,
      rl_contact_x: -1.5, rl_contact_y: 0.75, rr_contact_x: -1.5, rr_contact_y: -0.75}
  qd: {wheel_fl_spin: 50, wheel_fr_spin: 50, wheel_rl_spin: 50, wheel_rr_spin: 50,
       drive_fl: 50, drive_fr: 50, drive_rl: 50, drive_rr: 50}
inputs:
  tau_rack: "(2000*(0.05*if_positive(t - 1.001, 1, if_positive(t - 1, (t - 1)/0.001, 0)) + (lower_ball_fl_1 + lower_ball_fr_1)/2) + 100*(lower_ball_fl_1_d + lower_ball_fr_1_d)/2)/0.15"
  tau_drive_rl: "30 + 100 * (50 - (wheel_rl_spin_d + wheel_rr_spin_d) / 2)"   # an open differential: equal torques
  tau_drive_rr: "30 + 100 * (50 - (wheel_rl_spin_d + wheel_rr_spin_d) / 2)"   # from the mean rear spin (P: 100 N m s)
outputs:                    # besides the model's own outputs LTR, delta (mean front road-wheel angle), ...
  speed: "0.3 * (wheel_rl_spin_d + wheel_rr_spin_d) / 2"   # rear wheels' rolling speed r s (m/s)
  roll: load0_roll                                          # chassis roll angle (rad)
  a_y: "(-sin(load0_yaw)*contact_total_x + cos(load0_yaw)*contact_total_y)/1360"   # m/s^2: tire forces / mass, across the heading
  d_ref: "0.05*if_positive(t - 1.001, 1, if_positive(t - 1, (t - 1)/0.001, 0))"
plots:
  - [fl_normal, fr_normal, rl_normal, rr_normal]
  - [LTR]
  - [roll]
  - [a_y]
  - [delta, d_ref]
  - [speed]
  - {x: load0_x, y: [load0_y]}
