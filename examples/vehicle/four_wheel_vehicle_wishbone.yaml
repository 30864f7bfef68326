# The four-wheel vehicle of ../shared/specs/four_wheel_vehicle.md with the suspension and
# steering of its section "Beyond the paper" (docs/four_wheel_vehicle.md: the geometry,
# the DOF table, the deviations from the spec and the checks). World: x forward, y left,
# z up; chassis frame at the sprung centre of mass. The paper's vehicle stays in
# examples/four_wheel_vehicle.yaml. Built from general topology features only:
#
# * one arm per wheel, as the paper's: the tire's contact (a rolling base) with the slip
#   tire of the spec (rolling.law magic_formula: the horizontal springs relax the slip,
#   the force saturates at mu N; docs/topology.md "Tire laws"), the tire's compliance
#   (massless prismatic x, y and the unilateral z spring on the terrain platform), the wheel (rolling contact: heading, camber, spin), the drive joint (axle
#   bearing) and the upright; then the lower wishbone: its ball joint on the upright
#   (0.10 m below the wheel centre, on the vertical through it: the kingpin), the arm
#   (0.35 m, horizontal at the static load) and its chassis pivot `susp` about x with the
#   torsional spring k_wheel L^2 and damper c_wheel L^2 (the static preload as its rest
#   angle), ending in `mount`, a massless link welded to the chassis (rigid grasp, a
#   quarter of its inertia);
# * the upper wishbone: an arm on the upright (ball joint 0.10 m above the wheel centre),
#   0.35 m, whose tip is hinged to the chassis about x (a revolute grasp) 0.20 m above the
#   lower pivot: equal, parallel arms, so the upright translates without turning (no
#   caster or camber change) and the kingpin, the line through the two ball joints, stays
#   vertical through the wheel centre;
# * the steering: a rack on the chassis (a prismatic joint along y on a branch from the
#   front-left mount, i.e. fixed to the chassis) with two tie rods (universal joint at the
#   rack, ball joint at the steering arm: a massless load `tie_end_*` closes each loop) to
#   the steering arms (0.15 m, pointing at the rear axle's centre). The tie rods are as
#   long as the wishbones and parallel to them, so the steering arms' ends move on the
#   same arcs as the uprights: no bump steer. The rack's input tau_rack (N, > 0 steers
#   left) carries the spec's servo force tau / l_steer (the scenarios' input expression);
# * at the rear the same wishbones with a toe link instead of the rack (a universal +
#   ball rod from a chassis point on the pivot line to a 0.15 m arm pointing rearward);
# * mass: the spec's 25 kg carrier is split into upright 15 kg, lower arm 5 kg and upper
#   arm 5 kg (the tree's mass matrix must be regular, so a link with its own DOF has mass);
#   rack 2 kg and four rods 0.5 kg each are taken out of the chassis (1200 kg sprung in
#   total; the chassis body's centre of mass is shifted so that the sprung one stays at
#   the origin).
# Static design: every wishbone horizontal and the sprung centre of mass 0.55 m above the
# ground with every spring at its static deflection (rest angles and pivot heights below).
name: four_wheel_vehicle_wishbone
description: four-wheel vehicle with double wishbones, steering rack and tie rods
parameters:
  m_chassis: {value: 1200.0, unit: kg, description: "sprung mass: chassis body + rack + tie rods"}
  Ixx_chassis: {value: 400.0, unit: kg m^2}
  Iyy_chassis: {value: 1800.0, unit: kg m^2}
  Izz_chassis: {value: 2000.0, unit: kg m^2}
  m_upright: {value: 15.0, unit: kg, description: "upright and hub (of the spec's 25 kg carrier)"}
  I_upright: {value: 0.3, unit: kg m^2}
  m_lower: {value: 5.0, unit: kg, description: lower wishbone}
  m_upper: {value: 5.0, unit: kg, description: upper wishbone}
  I_arm: {value: 0.05, unit: kg m^2, description: "wishbone, about its transverse axes"}
  I_arm_axial: {value: 0.02, unit: kg m^2, description: "wishbone (an A-arm), about its own axis"}
  m_wheel: {value: 15.0, unit: kg}
  I_spin: {value: 0.8, unit: kg m^2}
  I_diam: {value: 0.45, unit: kg m^2}
  m_rack: {value: 2.0, unit: kg, description: steering rack (out of m_chassis)}
  m_tie: {value: 0.5, unit: kg, description: each tie rod and toe link (out of m_chassis)}
  a: {value: 1.1, unit: m, description: front axle ahead of the centre of mass}
  b: {value: 1.5, unit: m, description: rear axle behind the centre of mass}
  track: {value: 1.5, unit: m}
  r: {value: 0.3, unit: m, description: wheel radius (undeflected tire)}
  h_cg: {value: 0.55, unit: m, description: sprung centre of mass above the ground at rest}
  L_wb: {value: 0.35, unit: m, description: "lower wishbone: ball joint to chassis pivot"}
  L_upper: {value: 0.35, unit: m, description: "upper wishbone (= L_wb: parallel arms)"}
  h_ball: {value: 0.10, unit: m, description: ball joints below/above the wheel centre}
  L_tie: {value: 0.35, unit: m, description: "tie rod and toe link (= L_wb: no bump steer)"}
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
  mu: {value: 0.9, description: "peak friction (dry asphalt): D = mu N"}
  C_x: {value: 1.65, description: "Magic Formula shape factor, longitudinal"}
  C_y: {value: 1.3, description: "Magic Formula shape factor, lateral"}
  K_x: {value: 30.0, description: "longitudinal slip stiffness per unit load: K = K_x N"}
  K_y_front: {value: 12.0, unit: 1/rad, description: "front cornering stiffness per unit load"}
  K_y_rear: {value: 20.0, unit: 1/rad, description: "rear cornering stiffness per unit load"}
  N_floor: {value: 100.0, unit: N, description: "the slip law's load floor N_0 (2.6-3.5 % of the static loads)"}
  bump: {value: 0.0, unit: m, description: "terrain amplitude: h = bump sin(2 pi x / wavelength)"}
  wavelength: {value: 5.0, unit: m}
  g: {value: 9.81, unit: m/s^2}
gravity: [0, 0, -g]
arms:
  - name: fl
    base:
      rolling:
        radius: r
        tire: tire_z_fl
        terrain: "bump*sin(2*pi*x/wavelength)"
        resistance: f_roll
        law: {type: magic_formula, springs: [tire_x_fl, tire_y_fl], mu: mu, C_x: C_x, C_y: C_y,
              K_x: K_x, K_y: K_y_front, load_floor: N_floor, speed_floor: 0.1}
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
        mass: m_upright
        inertia: {ixx: I_upright, iyy: I_upright, izz: I_upright}
      - name: lower_arm_fl
        joint: {name: lower_ball_fl, type: spherical, sequence: zxy}
        offset: [0, 0, -h_ball]
        mass: m_lower
        com: [0, "-L_wb/2", 0]
        inertia: {ixx: I_arm, iyy: I_arm_axial, izz: I_arm}
      - name: mount_fl
        joint: {name: susp_fl, type: revolute, axis: [1, 0, 0], stiffness: "k_front*L_wb**2", damping: "c_front*L_wb**2", rest: "g*(m_chassis*b/(2*(a+b)) + (m_lower + m_upper)/2)/(k_front*L_wb)"}
        offset: [0, "-L_wb", 0]
        mass: 0
  - name: fr
    base:
      rolling:
        radius: r
        tire: tire_z_fr
        terrain: "bump*sin(2*pi*x/wavelength)"
        resistance: f_roll
        law: {type: magic_formula, springs: [tire_x_fr, tire_y_fr], mu: mu, C_x: C_x, C_y: C_y,
              K_x: K_x, K_y: K_y_front, load_floor: N_floor, speed_floor: 0.1}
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
        mass: m_upright
        inertia: {ixx: I_upright, iyy: I_upright, izz: I_upright}
      - name: lower_arm_fr
        joint: {name: lower_ball_fr, type: spherical, sequence: zxy}
        offset: [0, 0, -h_ball]
        mass: m_lower
        com: [0, "L_wb/2", 0]
        inertia: {ixx: I_arm, iyy: I_arm_axial, izz: I_arm}
      - name: mount_fr
        joint: {name: susp_fr, type: revolute, axis: [1, 0, 0], stiffness: "k_front*L_wb**2", damping: "c_front*L_wb**2", rest: "-g*(m_chassis*b/(2*(a+b)) + (m_lower + m_upper)/2)/(k_front*L_wb)"}
        offset: [0, "L_wb", 0]
        mass: 0
  - name: rl
    base:
      rolling:
        radius: r
        tire: tire_z_rl
        terrain: "bump*sin(2*pi*x/wavelength)"
        resistance: f_roll
        law: {type: magic_formula, springs: [tire_x_rl, tire_y_rl], mu: mu, C_x: C_x, C_y: C_y,
              K_x: K_x, K_y: K_y_rear, load_floor: N_floor, speed_floor: 0.1}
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
        mass: m_upright
        inertia: {ixx: I_upright, iyy: I_upright, izz: I_upright}
      - name: lower_arm_rl
        joint: {name: lower_ball_rl, type: spherical, sequence: zxy}
        offset: [0, 0, -h_ball]
        mass: m_lower
        com: [0, "-L_wb/2", 0]
        inertia: {ixx: I_arm, iyy: I_arm_axial, izz: I_arm}
      - name: mount_rl
        joint: {name: susp_rl, type: revolute, axis: [1, 0, 0], stiffness: "k_rear*L_wb**2", damping: "c_rear*L_wb**2", rest: "g*(m_chassis*a/(2*(a+b)) + (m_lower + m_upper)/2)/(k_rear*L_wb)"}
        offset: [0, "-L_wb", 0]
        mass: 0
  - name: rr
    base:
      rolling:
        radius: r
        tire: tire_z_rr
        terrain: "bump*sin(2*pi*x/wavelength)"
        resistance: f_roll
        law: {type: magic_formula, springs: [tire_x_rr, tire_y_rr], mu: mu, C_x: C_x, C_y: C_y,
              K_x: K_x, K_y: K_y_rear, load_floor: N_floor, speed_floor: 0.1}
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
        mass: m_upright
        inertia: {ixx: I_upright, iyy: I_upright, izz: I_upright}
      - name: lower_arm_rr
        joint: {name: lower_ball_rr, type: spherical, sequence: zxy}
        offset: [0, 0, -h_ball]
        mass: m_lower
        com: [0, "L_wb/2", 0]
        inertia: {ixx: I_arm, iyy: I_arm_axial, izz: I_arm}
      - name: mount_rr
        joint: {name: susp_rr, type: revolute, axis: [1, 0, 0], stiffness: "k_rear*L_wb**2", damping: "c_rear*L_wb**2", rest: "-g*(m_chassis*a/(2*(a+b)) + (m_lower + m_upper)/2)/(k_rear*L_wb)"}
        offset: [0, "L_wb", 0]
        mass: 0
  - name: upper_fl
    base: {body: upright_fl, position: [0, 0, h_ball]}
    links:
      - name: upper_arm_fl
        joint: {name: upper_ball_fl, type: spherical, sequence: zxy}
        mass: m_upper
        com: [0, "-L_upper/2", 0]
        inertia: {ixx: I_arm, iyy: I_arm_axial, izz: I_arm}
    tip: {position: [0, "-L_upper", 0], rpy: [0, "pi/2", 0]}
  - name: upper_fr
    base: {body: upright_fr, position: [0, 0, h_ball]}
    links:
      - name: upper_arm_fr
        joint: {name: upper_ball_fr, type: spherical, sequence: zxy}
        mass: m_upper
        com: [0, "L_upper/2", 0]
        inertia: {ixx: I_arm, iyy: I_arm_axial, izz: I_arm}
    tip: {position: [0, "L_upper", 0], rpy: [0, "pi/2", 0]}
  - name: upper_rl
    base: {body: upright_rl, position: [0, 0, h_ball]}
    links:
      - name: upper_arm_rl
        joint: {name: upper_ball_rl, type: spherical, sequence: zxy}
        mass: m_upper
        com: [0, "-L_upper/2", 0]
        inertia: {ixx: I_arm, iyy: I_arm_axial, izz: I_arm}
    tip: {position: [0, "-L_upper", 0], rpy: [0, "pi/2", 0]}
  - name: upper_rr
    base: {body: upright_rr, position: [0, 0, h_ball]}
    links:
      - name: upper_arm_rr
        joint: {name: upper_ball_rr, type: spherical, sequence: zxy}
        mass: m_upper
        com: [0, "L_upper/2", 0]
        inertia: {ixx: I_arm, iyy: I_arm_axial, izz: I_arm}
    tip: {position: [0, "L_upper", 0], rpy: [0, "pi/2", 0]}
  - name: steering_arm_fl
    base: {body: upright_fl, position: ["-l_steer*(a+b)/sqrt((a+b)**2 + (track/2)**2)", "-l_steer*(track/2)/sqrt((a+b)**2 + (track/2)**2)", 0]}
    links:
      - {name: steering_arm_fl, joint: {type: fixed}, mass: 0}
  - name: steering_arm_fr
    base: {body: upright_fr, position: ["-l_steer*(a+b)/sqrt((a+b)**2 + (track/2)**2)", "l_steer*(track/2)/sqrt((a+b)**2 + (track/2)**2)", 0]}
    links:
      - {name: steering_arm_fr, joint: {type: fixed}, mass: 0}
  - name: steering_arm_rl
    base: {body: upright_rl, position: [-l_steer, 0, 0]}
    links:
      - {name: steering_arm_rl, joint: {type: fixed}, mass: 0}
  - name: steering_arm_rr
    base: {body: upright_rr, position: [-l_steer, 0, 0]}
    links:
      - {name: steering_arm_rr, joint: {type: fixed}, mass: 0}
  - name: rack
    base: {body: mount_fl, position: ["-l_steer*(a+b)/sqrt((a+b)**2 + (track/2)**2)", "-(track/2 - L_wb)", h_ball]}
    links:
      - {name: rack, joint: {type: prismatic, axis: [0, -1, 0], actuated: true}, mass: m_rack}
  - name: tie_fl
    base: {body: rack, position: [0, "(track/2 - l_steer*(track/2)/sqrt((a+b)**2 + (track/2)**2) - L_tie)", 0]}
    links:
      - {name: tie_u_fl, joint: {type: revolute, axis: [0, 0, 1]}, mass: 0}
      - name: tie_fl
        joint: {name: tie_v_fl, type: revolute, axis: [1, 0, 0]}
        mass: m_tie
        com: [0, "L_tie/2", 0]
        inertia: {ixx: "m_tie*L_tie**2/12", iyy: 1.0e-4, izz: "m_tie*L_tie**2/12"}
    tip: {position: [0, "L_tie", 0]}
  - name: tie_fr
    base: {body: rack, position: [0, "-(track/2 - l_steer*(track/2)/sqrt((a+b)**2 + (track/2)**2) - L_tie)", 0]}
    links:
      - {name: tie_u_fr, joint: {type: revolute, axis: [0, 0, 1]}, mass: 0}
      - name: tie_fr
        joint: {name: tie_v_fr, type: revolute, axis: [1, 0, 0]}
        mass: m_tie
        com: [0, "-L_tie/2", 0]
        inertia: {ixx: "m_tie*L_tie**2/12", iyy: 1.0e-4, izz: "m_tie*L_tie**2/12"}
    tip: {position: [0, "-L_tie", 0]}
  - name: toe_rl
    base: {body: mount_rl, position: [-l_steer, 0, h_ball]}
    links:
      - {name: toe_u_rl, joint: {type: revolute, axis: [0, 0, 1]}, mass: 0}
      - name: toe_rl
        joint: {name: toe_v_rl, type: revolute, axis: [1, 0, 0]}
        mass: m_tie
        com: [0, "L_tie/2", 0]
        inertia: {ixx: "m_tie*L_tie**2/12", iyy: 1.0e-4, izz: "m_tie*L_tie**2/12"}
    tip: {position: [0, "L_tie", 0]}
  - name: toe_rr
    base: {body: mount_rr, position: [-l_steer, 0, h_ball]}
    links:
      - {name: toe_u_rr, joint: {type: revolute, axis: [0, 0, 1]}, mass: 0}
      - name: toe_rr
        joint: {name: toe_v_rr, type: revolute, axis: [1, 0, 0]}
        mass: m_tie
        com: [0, "-L_tie/2", 0]
        inertia: {ixx: "m_tie*L_tie**2/12", iyy: 1.0e-4, izz: "m_tie*L_tie**2/12"}
    tip: {position: [0, "-L_tie", 0]}
loads:
  - name: chassis
    mass: "m_chassis - m_rack - 4*m_tie"
    com: ["-((m_rack + 2*m_tie)*(a - l_steer*(a+b)/sqrt((a+b)**2 + (track/2)**2)) - 2*m_tie*(b + l_steer))/(m_chassis - m_rack - 4*m_tie)", 0, 0]
    inertia: {ixx: Ixx_chassis, iyy: Iyy_chassis, izz: Izz_chassis}
    grasps:
      - {arm: fl, share: 0.25, position: [a, "(track/2 - L_wb)", "r - g*(m_chassis*b/(2*(a+b)) + m_wheel + m_upright + m_lower + m_upper)/k_tire_z - h_cg - h_ball"]}
      - {arm: fr, share: 0.25, position: [a, "-(track/2 - L_wb)", "r - g*(m_chassis*b/(2*(a+b)) + m_wheel + m_upright + m_lower + m_upper)/k_tire_z - h_cg - h_ball"]}
      - {arm: rl, share: 0.25, position: [-b, "(track/2 - L_wb)", "r - g*(m_chassis*a/(2*(a+b)) + m_wheel + m_upright + m_lower + m_upper)/k_tire_z - h_cg - h_ball"]}
      - {arm: rr, share: 0.25, position: [-b, "-(track/2 - L_wb)", "r - g*(m_chassis*a/(2*(a+b)) + m_wheel + m_upright + m_lower + m_upper)/k_tire_z - h_cg - h_ball"]}
      - {arm: upper_fl, type: revolute, position: [a, "(track/2 - L_upper)", "r - g*(m_chassis*b/(2*(a+b)) + m_wheel + m_upright + m_lower + m_upper)/k_tire_z - h_cg + h_ball"], rpy: [0, "pi/2", 0]}
      - {arm: upper_fr, type: revolute, position: [a, "-(track/2 - L_upper)", "r - g*(m_chassis*b/(2*(a+b)) + m_wheel + m_upright + m_lower + m_upper)/k_tire_z - h_cg + h_ball"], rpy: [0, "pi/2", 0]}
      - {arm: upper_rl, type: revolute, position: [-b, "(track/2 - L_upper)", "r - g*(m_chassis*a/(2*(a+b)) + m_wheel + m_upright + m_lower + m_upper)/k_tire_z - h_cg + h_ball"], rpy: [0, "pi/2", 0]}
      - {arm: upper_rr, type: revolute, position: [-b, "-(track/2 - L_upper)", "r - g*(m_chassis*a/(2*(a+b)) + m_wheel + m_upright + m_lower + m_upper)/k_tire_z - h_cg + h_ball"], rpy: [0, "pi/2", 0]}
  - name: tie_end_fl
    mass: 0
    grasps:
      - {arm: tie_fl}
      - {arm: steering_arm_fl, type: ball}
  - name: tie_end_fr
    mass: 0
    grasps:
      - {arm: tie_fr}
      - {arm: steering_arm_fr, type: ball}
  - name: toe_end_rl
    mass: 0
    grasps:
      - {arm: toe_rl}
      - {arm: steering_arm_rl, type: ball}
  - name: toe_end_rr
    mass: 0
    grasps:
      - {arm: toe_rr}
      - {arm: steering_arm_rr, type: ball}
outputs:
  # the load transfer ratio, the roll-over warning: +-1 when one side carries nothing,
  # undefined (nan) while the four tires together carry under 1 N (airborne)
  LTR: "if_positive(fl_normal + rl_normal + fr_normal + rr_normal - 1, (fl_normal + rl_normal - fr_normal - rr_normal) / (fl_normal + rl_normal + fr_normal + rr_normal), nan)"
  # road-wheel angles relative to the chassis (rad, > 0 to the left): the upright turns
  # about the vertical kingpin only, so its lower ball joint's first (z) angle is -delta
  delta_fl: "-lower_ball_fl_1"
  delta_fr: "-lower_ball_fr_1"
  delta: "-(lower_ball_fl_1 + lower_ball_fr_1)/2"
  toe_rl: "-lower_ball_rl_1"
  toe_rr: "-lower_ball_rr_1"
