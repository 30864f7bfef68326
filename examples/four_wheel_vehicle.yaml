# The four-wheel full-suspension vehicle of seed paper 001 with the numbers of
# ../shared/specs/four_wheel_vehicle.md (see docs/four_wheel_vehicle.md: the figure, the
# DOF table and the checks). World: x forward, y left, z up; chassis frame at its centre
# of mass. Built from general topology features only:
#
# * one arm per wheel, from the tire's ground contact (a rolling base: no slip) through
#   the tire's compliance (three massless prismatic links: longitudinal x, lateral y and
#   the unilateral vertical z spring, whose ground end the terrain h(x, y) lifts: the
#   paper's terrain platform), the wheel (its rolling contact, 3 DOF: heading, camber,
#   spin), the drive joint (axle bearing; tau > 0 drives the wheel forward, braking is a
#   negative tau while moving forward), the carrier (upright), for the front wheels the
#   kingpin, the suspension arm to its chassis pivot (a leading arm in front, a trailing
#   arm at the rear: the wheel's spin lets its contact stay put as the arm swings, so the
#   wheel rate is the torsional spring's k / L^2 alone) with its torsional spring and
#   damper, and two pseudo joints at the pivot (the bearing's roll and yaw moments,
#   output as pseudo_torques);
# * the chassis: the common load all four arms hold (each tip carries a quarter of it);
# * the trapezoidal steering: a steering arm on each front carrier, pointing rearward and
#   inward at the rear axle's centre, joined by the tie rod (an arm on the left carrier
#   with a universal joint) whose end is the second common object, held by a ball grasp
#   of the right steering arm;
# * the spec's steering servo tau = k_servo (d_ref - d) - c_servo d' is the left
#   kingpin's spring and damper, with the input tau_steer_fl = k_servo d_ref (set
#   k_servo = c_servo = 0 for a pure steering torque).
# Static design: arms horizontal and the chassis centre of mass 0.55 m above the ground
# with every spring at its static deflection (the rest angles and pivot heights below
# are that hand calculation; the tie rod's 1 kg is left out of it, < 0.1 mm).
name: four_wheel_vehicle
description: four-wheel full-suspension vehicle on a terrain (seed paper 001)
parameters:
  m_chassis: {value: 1200.0, unit: kg}
  Ixx_chassis: {value: 400.0, unit: kg m^2}
  Iyy_chassis: {value: 1800.0, unit: kg m^2}
  Izz_chassis: {value: 2000.0, unit: kg m^2}
  m_carrier: {value: 25.0, unit: kg, description: "upright, hub, suspension links lumped"}
  I_carrier: {value: 0.5, unit: kg m^2}
  m_wheel: {value: 15.0, unit: kg}
  I_spin: {value: 0.8, unit: kg m^2}
  I_diam: {value: 0.45, unit: kg m^2}
  m_tie: {value: 1.0, unit: kg, description: tie rod}
  a: {value: 1.1, unit: m, description: front axle ahead of the centre of mass}
  b: {value: 1.5, unit: m, description: rear axle behind the centre of mass}
  track: {value: 1.5, unit: m}
  r: {value: 0.3, unit: m, description: wheel radius (undeflected tire)}
  h_cg: {value: 0.55, unit: m, description: centre of mass above the ground at rest}
  L_arm: {value: 0.4, unit: m, description: "suspension arm: wheel centre to pivot"}
  l_steer: {value: 0.15, unit: m, description: steering arm length}
  k_front: {value: 25000.0, unit: N/m, description: "front wheel rate (vertical, at the wheel)"}
  c_front: {value: 2000.0, unit: N s/m}
  k_rear: {value: 22000.0, unit: N/m}
  c_rear: {value: 1800.0, unit: N s/m}
  k_tire_z: {value: 200000.0, unit: N/m}
  c_tire_z: {value: 200.0, unit: N s/m}
  k_tire_xy: {value: 150000.0, unit: N/m}
  c_tire_xy: {value: 1000.0, unit: N s/m}
  f_roll: {value: 0.015, description: rolling-resistance coefficient}
  k_servo: {value: 2000.0, unit: N m/rad, description: steering servo gain}
  c_servo: {value: 100.0, unit: N m s/rad, description: steering servo damping}
  bump: {value: 0.0, unit: m, description: "terrain amplitude: h = bump sin(2 pi x / wavelength)"}
  wavelength: {value: 5.0, unit: m}
  g: {value: 9.81, unit: m/s^2}
gravity: [0, 0, -g]
arms:
  - name: fl
    base: {rolling: {radius: r, tire: tire_z_fl, terrain: "bump*sin(2*pi*x/wavelength)", resistance: f_roll}}
    links:
      - {name: tire_x_fl, joint: {type: prismatic, axis: [1, 0, 0], stiffness: k_tire_xy, damping: c_tire_xy}, mass: 0}
      - {name: tire_y_fl, joint: {type: prismatic, axis: [0, 1, 0], stiffness: k_tire_xy, damping: c_tire_xy}, mass: 0}
      - {name: tire_z_fl, joint: {type: prismatic, axis: [0, 0, 1], stiffness: k_tire_z, damping: c_tire_z, unilateral: true}, mass: 0}
      - name: wheel_fl
        joint: {type: spherical, sequence: zxy}
        mass: m_wheel
        inertia: {ixx: I_diam, iyy: I_spin, izz: I_diam}
      - name: upright_fl
        joint: {name: drive_fl, type: revolute, axis: [0, -1, 0], actuated: true}
        mass: m_carrier
        inertia: {ixx: I_carrier, iyy: I_carrier, izz: I_carrier}
      - {name: arm_fl, joint: {name: steer_fl, type: revolute, axis: [0, 0, -1], actuated: true, stiffness: k_servo, damping: c_servo}, mass: 0}
      - name: pivot_fl
        joint: {name: susp_fl, type: revolute, axis: [0, 1, 0], stiffness: "k_front*L_arm**2", damping: "c_front*L_arm**2", rest: "-g*m_chassis*b/(2*(a+b))/(k_front*L_arm)"}
        offset: [-L_arm, 0, 0]
        mass: 0
      - {name: bearing_x_fl, joint: {type: pseudo, axis: [1, 0, 0]}, mass: 0}
      - {name: bearing_z_fl, joint: {type: pseudo, axis: [0, 0, 1]}, mass: 0}
  - name: fr
    base: {rolling: {radius: r, tire: tire_z_fr, terrain: "bump*sin(2*pi*x/wavelength)", resistance: f_roll}}
    links:
      - {name: tire_x_fr, joint: {type: prismatic, axis: [1, 0, 0], stiffness: k_tire_xy, damping: c_tire_xy}, mass: 0}
      - {name: tire_y_fr, joint: {type: prismatic, axis: [0, 1, 0], stiffness: k_tire_xy, damping: c_tire_xy}, mass: 0}
      - {name: tire_z_fr, joint: {type: prismatic, axis: [0, 0, 1], stiffness: k_tire_z, damping: c_tire_z, unilateral: true}, mass: 0}
      - name: wheel_fr
        joint: {type: spherical, sequence: zxy}
        mass: m_wheel
        inertia: {ixx: I_diam, iyy: I_spin, izz: I_diam}
      - name: upright_fr
        joint: {name: drive_fr, type: revolute, axis: [0, -1, 0], actuated: true}
        mass: m_carrier
        inertia: {ixx: I_carrier, iyy: I_carrier, izz: I_carrier}
      - {name: arm_fr, joint: {name: steer_fr, type: revolute, axis: [0, 0, -1]}, mass: 0}
      - name: pivot_fr
        joint: {name: susp_fr, type: revolute, axis: [0, 1, 0], stiffness: "k_front*L_arm**2", damping: "c_front*L_arm**2", rest: "-g*m_chassis*b/(2*(a+b))/(k_front*L_arm)"}
        offset: [-L_arm, 0, 0]
        mass: 0
      - {name: bearing_x_fr, joint: {type: pseudo, axis: [1, 0, 0]}, mass: 0}
      - {name: bearing_z_fr, joint: {type: pseudo, axis: [0, 0, 1]}, mass: 0}
  - name: rl
    base: {rolling: {radius: r, tire: tire_z_rl, terrain: "bump*sin(2*pi*x/wavelength)", resistance: f_roll}}
    links:
      - {name: tire_x_rl, joint: {type: prismatic, axis: [1, 0, 0], stiffness: k_tire_xy, damping: c_tire_xy}, mass: 0}
      - {name: tire_y_rl, joint: {type: prismatic, axis: [0, 1, 0], stiffness: k_tire_xy, damping: c_tire_xy}, mass: 0}
      - {name: tire_z_rl, joint: {type: prismatic, axis: [0, 0, 1], stiffness: k_tire_z, damping: c_tire_z, unilateral: true}, mass: 0}
      - name: wheel_rl
        joint: {type: spherical, sequence: zxy}
        mass: m_wheel
        inertia: {ixx: I_diam, iyy: I_spin, izz: I_diam}
      - name: upright_rl
        joint: {name: drive_rl, type: revolute, axis: [0, -1, 0], actuated: true}
        mass: m_carrier
        inertia: {ixx: I_carrier, iyy: I_carrier, izz: I_carrier}
      - name: pivot_rl
        joint: {name: susp_rl, type: revolute, axis: [0, 1, 0], stiffness: "k_rear*L_arm**2", damping: "c_rear*L_arm**2", rest: "g*m_chassis*a/(2*(a+b))/(k_rear*L_arm)"}
        offset: [L_arm, 0, 0]
        mass: 0
      - {name: bearing_x_rl, joint: {type: pseudo, axis: [1, 0, 0]}, mass: 0}
      - {name: bearing_z_rl, joint: {type: pseudo, axis: [0, 0, 1]}, mass: 0}
  - name: rr
    base: {rolling: {radius: r, tire: tire_z_rr, terrain: "bump*sin(2*pi*x/wavelength)", resistance: f_roll}}
    links:
      - {name: tire_x_rr, joint: {type: prismatic, axis: [1, 0, 0], stiffness: k_tire_xy, damping: c_tire_xy}, mass: 0}
      - {name: tire_y_rr, joint: {type: prismatic, axis: [0, 1, 0], stiffness: k_tire_xy, damping: c_tire_xy}, mass: 0}
      - {name: tire_z_rr, joint: {type: prismatic, axis: [0, 0, 1], stiffness: k_tire_z, damping: c_tire_z, unilateral: true}, mass: 0}
      - name: wheel_rr
        joint: {type: spherical, sequence: zxy}
        mass: m_wheel
        inertia: {ixx: I_diam, iyy: I_spin, izz: I_diam}
      - name: upright_rr
        joint: {name: drive_rr, type: revolute, axis: [0, -1, 0], actuated: true}
        mass: m_carrier
        inertia: {ixx: I_carrier, iyy: I_carrier, izz: I_carrier}
      - name: pivot_rr
        joint: {name: susp_rr, type: revolute, axis: [0, 1, 0], stiffness: "k_rear*L_arm**2", damping: "c_rear*L_arm**2", rest: "g*m_chassis*a/(2*(a+b))/(k_rear*L_arm)"}
        offset: [L_arm, 0, 0]
        mass: 0
      - {name: bearing_x_rr, joint: {type: pseudo, axis: [1, 0, 0]}, mass: 0}
      - {name: bearing_z_rr, joint: {type: pseudo, axis: [0, 0, 1]}, mass: 0}
  - name: tie_rod
    base: {body: upright_fl, position: ["-l_steer*(a+b)/sqrt((a+b)**2 + (track/2)**2)", "-l_steer*(track/2)/sqrt((a+b)**2 + (track/2)**2)", 0]}
    links:
      - {name: tie_joint, joint: {type: revolute, axis: [1, 0, 0]}, mass: 0}
      - name: tie_rod
        joint: {name: tie_swing, type: revolute, axis: [0, 0, 1]}
        mass: m_tie
        com: [0, "-(track/2 - l_steer*(track/2)/sqrt((a+b)**2 + (track/2)**2))", 0]
        inertia: {ixx: "m_tie*(track - 2*l_steer*(track/2)/sqrt((a+b)**2 + (track/2)**2))**2/12", iyy: 1.0e-4, izz: "m_tie*(track - 2*l_steer*(track/2)/sqrt((a+b)**2 + (track/2)**2))**2/12"}
    tip: {position: [0, "-(track - 2*l_steer*(track/2)/sqrt((a+b)**2 + (track/2)**2))", 0]}
  - name: steering_arm_fr
    base: {body: upright_fr, position: ["-l_steer*(a+b)/sqrt((a+b)**2 + (track/2)**2)", "l_steer*(track/2)/sqrt((a+b)**2 + (track/2)**2)", 0]}
    links:
      - {name: steering_arm_fr, joint: {type: fixed}, mass: 0}
loads:
  - name: chassis
    mass: m_chassis
    inertia: {ixx: Ixx_chassis, iyy: Iyy_chassis, izz: Izz_chassis}
    grasps:
      - {arm: fl, share: 0.25, position: ["a - L_arm", "track/2", "r - g*(m_chassis*b/(2*(a+b)) + m_carrier + m_wheel)/k_tire_z - h_cg"]}
      - {arm: fr, share: 0.25, position: ["a - L_arm", "-track/2", "r - g*(m_chassis*b/(2*(a+b)) + m_carrier + m_wheel)/k_tire_z - h_cg"]}
      - {arm: rl, share: 0.25, position: ["-b + L_arm", "track/2", "r - g*(m_chassis*a/(2*(a+b)) + m_carrier + m_wheel)/k_tire_z - h_cg"]}
      - {arm: rr, share: 0.25, position: ["-b + L_arm", "-track/2", "r - g*(m_chassis*a/(2*(a+b)) + m_carrier + m_wheel)/k_tire_z - h_cg"]}
  - name: tie_end
    mass: 0
    grasps:
      - {arm: tie_rod}
      - {arm: steering_arm_fr, type: ball}
outputs:
  # the load transfer ratio, the roll-over warning: +-1 when one side carries nothing,
  # undefined (nan) while the four tires together carry under 1 N (airborne)
  LTR: "if_positive(fl_normal + rl_normal + fr_normal + rr_normal - 1, (fl_normal + rl_normal - fr_normal - rr_normal) / (fl_normal + rl_normal + fr_normal + rr_normal), nan)"
