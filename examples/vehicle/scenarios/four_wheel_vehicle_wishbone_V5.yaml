# V5 ramp steer (specs/four_wheel_vehicle.md, ISO 4138 style) on the wishbone vehicle:
# 15 m/s held by the rear drive (equal torques from the mean rear spin, as in V3) on flat
# ground; d_ref rises from 0 at 0.5 deg/s (the servo
# as in V3) until the lateral acceleration stops growing. The understeer curve (road-wheel
# angle delta against a_y) and the limit a_y are the output
# (examples/four_wheel_vehicle_wishbone_report.py). 40 s reach d_ref = 20 deg.
description: V5 ramp steer at 15 m/s (wishbone vehicle)
duration: 40.0
output_step: 0.02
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
  tau_rack: "(2000*(0.5*pi/180*t + (lower_ball_fl_1 + lower_ball_fr_1)/2) + 100*(lower_ball_fl_1_d + lower_ball_fr_1_d)/2)/0.15"
  tau_drive_rl: "30 + 100 * (50 - (wheel_rl_spin_d + wheel_rr_spin_d) / 2)"   # an open differential: equal torques
  tau_drive_rr: "30 + 100 * (50 - (wheel_rl_spin_d + wheel_rr_spin_d) / 2)"   # from the mean rear spin (P: 100 N m s)
outputs:                    # besides the model's own outputs LTR, delta (mean front road-wheel angle), ...
  speed: "0.3 * (wheel_rl_spin_d + wheel_rr_spin_d) / 2"   # rear wheels' rolling speed r s (m/s)
  roll: load0_roll                                          # chassis roll angle (rad)
  a_y: "(-sin(load0_yaw)*contact_total_x + cos(load0_yaw)*contact_total_y)/1360"   # m/s^2: tire forces / mass, across the heading
  d_ref: "0.5*pi/180*t"
plots:
  - [fl_normal, fr_normal, rl_normal, rr_normal]
  - [LTR]
  - [roll]
  - [a_y]
  - [delta, d_ref]
  - [speed]
  - {x: load0_x, y: [load0_y]}
