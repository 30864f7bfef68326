# The roll-over map (docs/sweeps.md): the fishhook of scenario V4
# (examples/scenarios/four_wheel_vehicle_V4.yaml) at speed v from 10 to 30 m/s and steering
# amplitude A from 0.02 to 0.2 rad, 20 x 20 = 400 cases. As in V4: the steering servo's
# reference d_ref ramps to A in 0.5 s, to -A at 1.5 s and holds (tau_steer_fl = 2000 d_ref);
# the rear drive holds the speed (30 N m + 50 N m per rad/s of spin error, spin = v / r,
# r = 0.3 m); the stop condition ends a run where the front wheels have tipped ~1 rad.
# Shortened to the first 3 s of the manoeuvre (V4 runs 4 s) with rows every 0.01 s and
# tolerances 1e-7 (V4: 0.005 s, 1e-8) to fit the machine: see docs/sweeps.md.
description: V4 fishhook over speed x amplitude, 3 s
variables:
  speed: {from: 10.0, to: 30.0, count: 20}       # m/s
  amplitude: {from: 0.02, to: 0.2, count: 20}    # rad, the steering reference's amplitude
set:
  duration: 3.0
  output_step: 0.01
  rtol: 1.0e-7
  atol: 1.0e-7
  initial:
    qd: {wheel_fl_spin: "speed / 0.3", wheel_fr_spin: "speed / 0.3",
         wheel_rl_spin: "speed / 0.3", wheel_rr_spin: "speed / 0.3",
         drive_fl: "speed / 0.3", drive_fr: "speed / 0.3",
         drive_rl: "speed / 0.3", drive_rr: "speed / 0.3"}
  inputs:
    tau_steer_fl: {table: [[0, 0], [0.5, "2000 * amplitude"], [1.5, "-2000 * amplitude"],
                           [4, "-2000 * amplitude"]]}
    tau_drive_rl: "30 + 50 * (speed / 0.3 - wheel_rl_spin_d)"
    tau_drive_rr: "30 + 50 * (speed / 0.3 - wheel_rr_spin_d)"
metrics:
  max_abs_LTR: {max_abs: LTR}                                   # the roll-over warning
  lift_off: {first_below: [fl_normal, fr_normal, rl_normal, rr_normal], value: 1.0e-6}  # s
  min_normal: {min: [fl_normal, fr_normal, rl_normal, rr_normal]}                      # N
  max_roll: {max_abs: roll}                                     # rad (the scenario's output)
  final_speed: {final: speed}                                   # m/s
trajectories: [0, 399]
plots:
  - {heatmap: max_abs_LTR, x: speed, y: amplitude, contour: 1.0}
  - {heatmap: lift_off, x: speed, y: amplitude}
