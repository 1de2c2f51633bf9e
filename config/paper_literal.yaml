# crane_twin: config/crane.yaml with Table 3's friction taken literally.
#
# The same file as config/crane.yaml except friction.presliding_stiffness_max,
# which is set to the largest value the schema takes (1e15, a bound that never
# binds): the bristle stiffness acting on a
# joint is sigma0*N as Table 3 prints sigma0, without the bound that
# config/crane.yaml adds. RK4 at 1e-4 s does not resolve the telescope's
# pre-sliding mode then: `crane-twin simulate --check-convergence` flags the
# result (docs/analysis.md, "Convergence: the paper's tables and the RK4 step").
#
# crane_twin: every physical parameter of the 19-DOF forest crane model.
#
# Each leaf is {value, unit, origin}. origin is "paper Table N" / "paper sec. N"
# when the value is printed in the paper (../shared/seed, Szczotka et al.), or
# "estimate: <reason>" when the paper is silent (model_notes.md sec. 5).
# Frames: base frame b (origin on the column axis, z up, footprint along +y),
# link frames (c,1..7) exactly as the paper's transforms, seat frame s.
# Inertia tensors are about the body's centre of mass, in the body frame.
# crane_twin.model.parameters validates this file on load (keys, types,
# units, ranges, positive-definite inertias).

gravity: {value: 9.81, unit: m/s^2, origin: "paper nomenclature g; standard value"}

base:
  mass: {value: 12000.0, unit: kg, origin: "estimate: forwarder frame with bunk, model_notes.md sec. 5"}
  com: {value: [0.0, 4.5, 0.0], unit: m, origin: "estimate: middle of the 9 m footprint, at the base frame's height"}
  inertia: {value: [[82000.0, 0.0, 0.0], [0.0, 10000.0, 0.0], [0.0, 0.0, 90000.0]], unit: kg*m^2, origin: "estimate: uniform box 3 m x 9 m x 1 m"}
  support_points: {value: [[1.5, 0.0, -0.57], [1.5, 1.0, -0.57], [1.5, 8.0, -0.57], [1.5, 9.0, -0.57], [-1.5, 9.0, -0.57], [-1.5, 8.0, -0.57], [-1.5, 1.0, -0.57], [-1.5, 0.0, -0.57]], unit: m, origin: "paper Table 1 (x, y, z of E_b^(i) in the base frame)"}
  support_stiffness: {value: [3.0e+6, 3.0e+6, 1.0e+7], unit: N/m, origin: "paper Table 1 (s_x, s_y, s_z, every support)"}
  support_damping: {value: [5.0e+4, 5.0e+4, 9.0e+4], unit: N*s/m, origin: "paper Table 1 (d_x, d_y, d_z, every support)"}

links:
  lengths: {value: [1.80, 3.68, 0.24, 0.26], unit: m, origin: "estimate: l(c,1), l(c,2), l(c,5), l(c,6) of a published forwarder crane model, model_notes.md sec. 5"}
  jib_length: {value: 2.43, unit: m, origin: "estimate: model_notes.md sec. 5; z(c,4) >= jib_length (z(c,4) is the pivot-to-tip distance)"}
  telescope_stroke: {value: 2.2, unit: m, origin: "estimate: model_notes.md sec. 5"}
  column:
    mass: {value: 420.0, unit: kg, origin: "estimate: scaled from a published PATU 655 model"}
    com: {value: [0.0, 0.0, 0.9], unit: m, origin: "estimate: mid-height of the 1.8 m column"}
    inertia: {value: [[120.0, 0.0, 0.0], [0.0, 120.0, 0.0], [0.0, 0.0, 26.0]], unit: kg*m^2, origin: "estimate: tube r = 0.25 m, h = 1.8 m"}
  boom:
    mass: {value: 380.0, unit: kg, origin: "estimate: scaled from a published PATU 655 model"}
    com: {value: [1.84, 0.0, 0.0], unit: m, origin: "estimate: mid-length along x(c,2)"}
    inertia: {value: [[5.0, 0.0, 0.0], [0.0, 430.0, 0.0], [0.0, 0.0, 430.0]], unit: kg*m^2, origin: "estimate: slender box 3.68 m x 0.25 m x 0.3 m"}
  jib:
    mass: {value: 220.0, unit: kg, origin: "estimate: scaled from a published PATU 655 model"}
    com: {value: [0.0, -1.215, 0.0], unit: m, origin: "estimate: mid-length along -y(c,3), the telescope direction"}
    inertia: {value: [[108.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 108.0]], unit: kg*m^2, origin: "estimate: slender box 2.43 m x 0.2 m x 0.25 m"}
  telescope:
    mass: {value: 110.0, unit: kg, origin: "estimate: scaled from a published PATU 655 model"}
    com: {value: [0.0, 0.0, -1.2], unit: m, origin: "estimate: 2.4 m beam ending at the tip (frame (c,4) origin)"}
    inertia: {value: [[53.0, 0.0, 0.0], [0.0, 53.0, 0.0], [0.0, 0.0, 0.6]], unit: kg*m^2, origin: "estimate: slender box 2.4 m x 0.15 m x 0.15 m"}
  hanger:
    mass: {value: 10.0, unit: kg, origin: "estimate: model_notes.md sec. 5"}
    com: {value: [0.12, 0.0, 0.0], unit: m, origin: "estimate: mid-length along x(c,5)"}
    inertia: {value: [[0.01, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.05]], unit: kg*m^2, origin: "estimate: rod 0.24 m"}
  rotator:
    mass: {value: 60.0, unit: kg, origin: "estimate: rotator housing, model_notes.md sec. 5"}
    com: {value: [0.0, 0.13, 0.0], unit: m, origin: "estimate: mid-length along y(c,6)"}
    inertia: {value: [[0.6, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.6]], unit: kg*m^2, origin: "estimate: cylinder r = 0.13 m, h = 0.26 m"}
  grapple:
    mass: {value: 250.0, unit: kg, origin: "estimate: model_notes.md sec. 5"}
    com: {value: [0.0, 0.0, 0.3], unit: m, origin: "estimate: mid-length along z(c,7), which points down when hanging"}
    inertia: {value: [[14.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 8.0]], unit: kg*m^2, origin: "estimate: grapple 0.6 m high, jaws 0.9 m wide"}

load:
  mass: {value: 970.0, unit: kg, origin: "paper sec. 3.1 (m(c,7) load, cases F)"}
  length: {value: 5.0, unit: m, origin: "estimate: model_notes.md sec. 5; log axis along x(c,7)"}
  diameter: {value: 0.55, unit: m, origin: "estimate: model_notes.md sec. 5 (970 kg at ~820 kg/m^3)"}
  com_depth: {value: 0.7, unit: m, origin: "estimate: log axis 0.7 m below the rotator along z(c,7); the offset d of the case is along x(c,7)"}

seat:
  mass: {value: 105.0, unit: kg, origin: "paper sec. 3.2 (80 kg operator + 25 kg seat)"}
  com: {value: [0.0, 0.0, 0.2], unit: m, origin: "estimate: seated operator's CoM 0.2 m above the seat frame origin"}
  inertia: {value: [[8.0, 0.0, 0.0], [0.0, 7.0, 0.0], [0.0, 0.0, 4.0]], unit: kg*m^2, origin: "estimate: seated 80 kg operator plus seat frame"}
  seat_points: {value: [[-0.25, 0.25, -0.05], [0.25, 0.25, -0.05], [0.25, -0.25, -0.05], [-0.25, -0.25, -0.05]], unit: m, origin: "paper Table 2 (E_s^(i) in the seat frame)"}
  column_points: {value: [[-0.85, 0.25, 1.4], [-0.35, 0.25, 1.4], [-0.35, -0.25, 1.4], [-0.85, -0.25, 1.4]], unit: m, origin: "paper Table 2 (E_s^(i) in the column frame (c,1))"}
  support_stiffness: {value: [1.0e+3, 1.0e+3, 9.0e+3], unit: N/m, origin: "paper Table 2 (s_x, s_y, s_z, every support)"}
  support_damping: {value: [40.0, 40.0, 120.0], unit: N*s/m, origin: "paper Table 2 (d_x, d_y, d_z; set to 0 in cases D0)"}

# Flexible drives t = s (q_dr - q) + d (qd_dr - qd) on psi(c,1), psi(c,2),
# psi(c,3), z(c,4), psi(c,7); the hanging links psi(c,5), psi(c,6) are free.
drives:
  stiffness: {value: [5.0e+6, 1.0e+7, 5.0e+6, 2.0e+6, 1.0e+5], unit: "N*m/rad | N/m", origin: "estimate: hydraulic drives, 1-3 Hz crane modes (model_notes.md sec. 5); order slew, boom, jib, telescope [N/m], rotator"}
  damping: {value: [1.8e+5, 2.7e+5, 9.5e+4, 1.3e+4, 4.2e+3], unit: "N*m*s/rad | N*s/m", origin: "estimate: damping ratio ~0.15 of each loaded drive mode"}

# LuGre (paper eq. 2.1) in all 7 joints, coefficient reading (docs/model.md):
# mu = sigma0 z + sigma1 zdot + sigma2 qd dimensionless, g = mu_k + (mu_s - mu_k)
# exp(-(qd/qd_S)^2), friction t_f = mu N with N the joint's normal load from the
# Newton-Euler reactions [N*m of torque per unit mu | N]. Table 3's sigma
# units are read as per unit normal load (1/rad, 1/m; s/rad, s/m). The
# pre-sliding stiffness sigma0*N acting on the joint is bounded by
# presliding_stiffness_max (sigma1 scaled alike), which keeps RK4 at 1e-4 s
# stable. reading: force keeps the former reading (sigma0 in N*m/rad).
friction:
  reading: {value: coefficient, unit: "-", origin: "choice: paper eq. 2.1 as written (mu = sigma0 z + sigma1 zdot + sigma2 qd dimensionless, friction = mu N); the force reading (sigma0 in N*m/rad) gives bristle deflections of 0.1-0.2 rad in the slew and no stick-slip (docs/model.md, 'Friction and the paper's findings')"}
  set1_mu_k: {value: [0.15, 0.10, 0.10, 0.10, 0.15, 0.15, 0.15], unit: "-", origin: "paper Table 3 Set-1"}
  set1_mu_s: {value: [0.20, 0.15, 0.20, 0.20, 0.20, 0.20, 0.20], unit: "-", origin: "paper Table 3 Set-1"}
  set2_mu_k: {value: [0.07, 0.07, 0.05, 0.20, 0.20, 0.20, 0.10], unit: "-", origin: "paper Table 3 Set-2"}
  set2_mu_s: {value: [0.10, 0.10, 0.15, 0.30, 0.35, 0.35, 0.15], unit: "-", origin: "paper Table 3 Set-2"}
  transition_velocity: {value: [0.005, 0.005, 0.005, 0.005, 0.005, 0.005, 0.005], unit: "rad/s | m/s", origin: "paper Table 3"}
  sigma0: {value: [1.0e+5, 1.0e+5, 1.0e+5, 1.0e+7, 1.0e+5, 1.0e+5, 1.0e+5], unit: "N*m/rad | N/m", origin: "paper Table 3 (10^5 joints 1-3, 10^7 telescope, 10^5 joints 5-7)"}
  sigma1: {value: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0], unit: "N*m*s/rad | N*s/m", origin: "paper Table 3"}
  sigma2: {value: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], unit: "N*m*s/rad | N*s/m", origin: "paper Table 3"}
  pin_radius: {value: [0.20, 0.035, 0.03, 1.0, 0.02, 0.02, 0.05], unit: m, origin: "estimate: slew bearing 0.20, boom 0.035, jib 0.03 (model_notes.md sec. 5), link pins 0.02, rotator bearing 0.05; the telescope entry is unused (prismatic)"}
  axial_factor: {value: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], unit: "-", origin: "estimate: share of the axial load that loads the friction radius (1 for the slew ring and the rotator's thrust bearing, 0 for pins whose lugs take the axial load)"}
  span: {value: [0.40, 0.30, 0.25, 0.60, 0.10, 0.10, 0.10], unit: m, origin: "estimate: bearing/lug spacing turning the bending reaction into pad forces 2|M|/span; telescope: the smallest pad distance (model_notes.md sec. 5: 0.6 m), see telescope_length"}
  presliding_stiffness_max: {value: [1.0e+15, 1.0e+15, 1.0e+15, 1.0e+15, 1.0e+15, 1.0e+15, 1.0e+15], unit: "N*m/rad | N/m", origin: "paper Table 3 as printed: no bound on the bristle stiffness sigma0*N (1e15 = the largest value the schema allows); config/crane.yaml bounds it"}
  telescope_length: {value: 2.4, unit: m, origin: "estimate: telescope beam 2.4 m (links.telescope com at -1.2 m); its rear slide pad at the inner end, the front pad in the jib mouth (links.jib_length from the pivot): the pads carry the bending moment about their midpoint over their distance (2.4 m retracted, 0.8 m at 1.6 m extension; never below span); 0 = fixed span about the tip"}

# Output points (ISO 2631-1 axes = the carrying body's x fore-aft, y lateral, z vertical).
points:
  seat_mount: {value: [-0.6, 0.0, 1.4], unit: m, origin: "estimate: centre of the four seat mounts on the column (paper Table 2), column frame"}
  seat: {value: [0.0, 0.0, 0.05], unit: m, origin: "estimate: seat surface (cushion), seat frame"}
  backrest: {value: [-0.25, 0.0, 0.35], unit: m, origin: "estimate: backrest at lumbar height, seat frame"}
  feet: {value: [-0.15, 0.0, 0.95], unit: m, origin: "estimate: floor plate under the operator's feet, column frame"}

# Operating cycle (paper sec. 3.1, Fig. 3): knots of piecewise quintics.
cycle:
  slew: {value: [0.0, 3.14159265358979], unit: rad, origin: "paper sec. 3.1 (column slews 0 -> 180 deg)"}
  slew_times: {value: [2.0, 5.0, 9.0], unit: s, origin: "paper sec. 3.1 (90 deg at 5 s, end with the telescope at 9 s); start 2.0 s estimate: with the lift"}
  slew_mid_velocity: {value: 0.55, unit: rad/s, origin: "estimate: slew rate at the 90 deg knot, monotone profile"}
  boom: {value: 0.4363323129985824, unit: rad, origin: "estimate: boom held at 25 deg"}
  jib: {value: [1.0471975511965976, 1.3089969389957472], unit: rad, origin: "estimate: jib 60 deg at rest, lifts to 75 deg"}
  lift_times: {value: [2.0, 3.5], unit: s, origin: "paper sec. 3.1 (lift starts after 2 s); duration estimate"}
  lower_times: {value: [10.0, 12.5], unit: s, origin: "paper sec. 3.1 (load down by 13 s); start estimate"}
  telescope: {value: [4.03, 2.43], unit: m, origin: "estimate: 1.6 m extended at the start, minimum length (jib_length) at the end"}
  telescope_times: {value: [5.0, 9.0], unit: s, origin: "paper sec. 3.1 (from 5 s to minimum length at 9 s)"}
  rotator: {value: 0.0, unit: rad, origin: "estimate: grapple rotator held"}
  end_time: {value: 13.0, unit: s, origin: "paper sec. 3.1 and eq. 4.1 (t = 13 s)"}
  # Drive functions (crane_twin/drives.py): each motion's velocity-profile family, the S-curve's
  # jerk limit (used when shape is s_curve; >= 32 distance / duration^3) and a time scaling.
  profile:
    slew:
      shape: {value: quintic, unit: "-", origin: "paper sec. 3.1 cycle: rest-to-rest quintics"}
      jerk: {value: 0.6, unit: rad/s^3, origin: "estimate: twice the S-curve minimum 0.29 rad/s^3 of 180 deg in 7 s"}
      time_scale: {value: 1.0, unit: "-", origin: "paper sec. 3.1 timing"}
    lift:
      shape: {value: quintic, unit: "-", origin: "paper sec. 3.1 cycle: rest-to-rest quintics"}
      jerk: {value: 5.0, unit: rad/s^3, origin: "estimate: twice the S-curve minimum 2.5 rad/s^3 of 15 deg in 1.5 s"}
      time_scale: {value: 1.0, unit: "-", origin: "paper sec. 3.1 timing"}
    lower:
      shape: {value: quintic, unit: "-", origin: "paper sec. 3.1 cycle: rest-to-rest quintics"}
      jerk: {value: 1.2, unit: rad/s^3, origin: "estimate: twice the S-curve minimum 0.54 rad/s^3 of 15 deg in 2.5 s"}
      time_scale: {value: 1.0, unit: "-", origin: "paper sec. 3.1 timing"}
    telescope:
      shape: {value: quintic, unit: "-", origin: "paper sec. 3.1 cycle: rest-to-rest quintics"}
      jerk: {value: 1.6, unit: m/s^3, origin: "estimate: twice the S-curve minimum 0.8 m/s^3 of 1.6 m in 4 s"}
      time_scale: {value: 1.0, unit: "-", origin: "paper sec. 3.1 timing"}
