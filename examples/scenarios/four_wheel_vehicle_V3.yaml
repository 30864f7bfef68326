# V3 step steer (specs/four_wheel_vehicle.md): 15 m/s on flat ground; the steering PD
# servo tau = 2000 (d_ref - d) - 100 d' is the left kingpin's spring and damper (k_servo,
# c_servo), so the input is tau_steer_fl = 2000 d_ref; d_ref steps from 0 to 0.05 rad at
# t = 1 s (within 1 ms); the rear drive holds the speed as in V2; 4 s.
description: V3 step steer at 15 m/s
duration: 4.0
output_step: 0.005
rtol: 1.0e-8
atol: 1.0e-8
stop: "wheel_fl_camber**2 + wheel_fr_camber**2 - 2.0"   # front wheels tipped ~1 rad: rolled over
initial:
  q: {tire_z_fl: -0.018964, tire_z_fr: -0.018964, tire_z_rl: -0.014414, tire_z_rr: -0.014414,
      fl_contact_x: 1.1, fl_contact_y: 0.75, fr_contact_x: 1.1, fr_contact_y: -0.75,
      rl_contact_x: -1.5, rl_contact_y: 0.75, rr_contact_x: -1.5, rr_contact_y: -0.75}
  qd: {wheel_fl_spin: 50, wheel_fr_spin: 50, wheel_rl_spin: 50, wheel_rr_spin: 50,
       drive_fl: 50, drive_fr: 50, drive_rl: 50, drive_rr: 50}
inputs:
  tau_steer_fl: {table: [[0, 0], [1.0, 0], [1.001, 100], [4, 100]]}
  tau_drive_rl: "30 + 50 * (50 - wheel_rl_spin_d)"   # holds speed: feedforward
  tau_drive_rr: "30 + 50 * (50 - wheel_rr_spin_d)"   # (rolling resistance) + P
outputs:                    # besides the model's own output LTR (the roll-over warning)
  speed: "0.3 * (wheel_rl_spin_d + wheel_rr_spin_d) / 2"   # rear wheels' rolling speed r s (m/s)
  roll: load0_roll                                          # chassis roll angle (rad)
plots:
  - [fl_normal, fr_normal, rl_normal, rr_normal]
  - [LTR]
  - [roll]
  - [speed]
  - {x: load0_x, y: [load0_y]}
  - [steer_fl, steer_fr]
