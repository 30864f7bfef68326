# V4 fishhook (specs/four_wheel_vehicle.md): 20 m/s; d_ref ramps from 0 to 0.12 rad in
# 0.5 s, then to -0.12 rad in 1 s, and holds (tau_steer_fl = 2000 d_ref through the
# servo, as in V3); the rear drive holds the speed; 4 s. The output of interest is the
# LTR (the roll-over warning: |LTR| = 1 means the wheels of one side carry nothing) and
# the moment of any wheel lift-off, which `soagen simulate` reports. The tires do not
# slip (the model has no friction limit), so the manoeuvre lifts wheels off the ground;
# the model holds until a wheel stays off (docs/four_wheel_vehicle.md).
description: V4 fishhook at 20 m/s
duration: 4.0
output_step: 0.005
rtol: 1.0e-8
atol: 1.0e-8
stop: "wheel_fl_camber**2 + wheel_fr_camber**2 - 2.0"   # front wheels tipped ~1 rad: rolled over
initial:
  q: {tire_z_fl: -0.018964, tire_z_fr: -0.018964, tire_z_rl: -0.014414, tire_z_rr: -0.014414,
      fl_contact_x: 1.1, fl_contact_y: 0.75, fr_contact_x: 1.1, fr_contact_y: -0.75,
      rl_contact_x: -1.5, rl_contact_y: 0.75, rr_contact_x: -1.5, rr_contact_y: -0.75}
  qd: {wheel_fl_spin: 66.6667, wheel_fr_spin: 66.6667, wheel_rl_spin: 66.6667, wheel_rr_spin: 66.6667,
       drive_fl: 66.6667, drive_fr: 66.6667, drive_rl: 66.6667, drive_rr: 66.6667}
inputs:
  tau_steer_fl: {table: [[0, 0], [0.5, 240], [1.5, -240], [4, -240]]}
  tau_drive_rl: "30 + 50 * (66.6667 - wheel_rl_spin_d)"   # holds speed: feedforward
  tau_drive_rr: "30 + 50 * (66.6667 - wheel_rr_spin_d)"   # (rolling resistance) + P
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
