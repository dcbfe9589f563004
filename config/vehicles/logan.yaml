# Renault (Dacia) Logan on the 4-poster rig: the car of Shojaeefard, Khalkhali & Yarmohammadisatri,
# "An efficient sensitivity analysis method for modified geometry of Macpherson suspension based on
# Pearson correlation coefficient", Vehicle System Dynamics 55:6 (2017) 827-852, Table 1.
# Every entry: value, unit (SI, or deg for keys ending in _deg, converted to rad on load), source.
# "Table 1" = measured values printed in the paper; "assumed: ..." = not in the paper, with the reason.
# Vehicle frame: origin at the midpoint of the front wheel centres, x rearward, y to the left, z up.
name: renault_logan

body:
  mass: {value: 1060.0, unit: kg, source: "Table 1 (total vehicle mass)"}
  wheelbase: {value: 2.630, unit: m, source: "Table 1 (2630 mm)"}
  cg_x: {value: 0.9724, unit: m, source: "Table 1 (x = 972.4 mm); read as rearward of the front axle"}
  cg_y: {value: 0.0111, unit: m, source: "Table 1 (y = 11.1 mm); sign not printed, taken as to the left"}
  cg_z: {value: 0.3702, unit: m, source: "Table 1 (z = 370.2 mm; ADAMS origin height unknown; unused by the vertical model)"}
  track_front: {value: 1.466, unit: m, source: "assumed: Dacia Logan (2004) data-sheet front track; not in the paper"}
  track_rear: {value: 1.456, unit: m, source: "assumed: Dacia Logan (2004) data-sheet rear track; not in the paper"}
  inertia_pitch: {value: 1500.0, unit: kg m^2, source: "assumed: sprung body about its CG, dynamic index 1 (M_b a b = 955*0.914*1.716 = 1498)"}
  inertia_roll: {value: 350.0, unit: kg m^2, source: "assumed: sprung body about its CG, radius of gyration 0.6 m (955*0.6^2 = 344)"}
  front_strut_x: {value: 0.0454, unit: m, source: "assumed: strut top = top mount w, 45.4 mm behind the ball joint (gives 4.0 deg caster, see kinematics)"}
  front_strut_y: {value: 0.530, unit: m, source: "assumed: half front track 0.733 - ball joint 0.075 inboard of wheel plane - w 0.128 inboard of q (paper A, alpha, C, theta0)"}
  rear_spring_x: {value: 2.630, unit: m, source: "assumed: rear wheel rate acts at the rear axle line"}
  rear_spring_y: {value: 0.728, unit: m, source: "assumed: rear wheel rate acts in the wheel plane (half rear track), since it is a wheel rate"}
  gravity: {value: 9.81, unit: m/s^2, source: "standard gravity"}

front:   # the paper's modified Macpherson geometry model, one front corner
  ms: {value: 328.0, unit: kg, source: "Table 1 (sprung mass for suspension)"}
  mu: {value: 22.5, unit: kg, source: "Table 1 (unsprung mass for suspension)"}
  ks: {value: 30000.0, unit: N/m, source: "Table 1 (strut spring coefficient)"}
  cs: {value: 1350.0, unit: N s/m, source: "Table 1 (strut damping coefficient)"}
  kt: {value: 210000.0, unit: N/m, source: "Table 1 (tyre stiffness)"}
  A: {value: 0.658, unit: m, source: "Table 1 (|ow|, arm pivot to strut top, Fig. 6)"}
  B: {value: 0.262, unit: m, source: "Table 1 (|op|, arm pivot to strut-line/arm intersection, Fig. 6)"}
  C: {value: 0.31, unit: m, source: "Table 1 (|oq|, control-arm length, Fig. 6)"}
  alpha_deg: {value: 74.0, unit: deg, source: "Table 1 (angle of ow above the y axis)"}
  theta0_deg: {value: 3.0, unit: deg, source: "Table 1 (static control-arm angle, arm pointing outward and down)"}
  tyre: {value: linear, unit: "-", source: "the paper's bilateral spring; 'unilateral': the load never drops below 0 (the wheel lifts off its pad)"}

rear:    # twist-beam rear corners: linear quarter-car corners (no data in the paper)
  ms: {value: 166.0, unit: kg, source: "assumed: rear static sprung load per corner from the Table 1 CG, body mass 955 kg"}
  mu: {value: 30.0, unit: kg, source: "assumed: wheel, tyre, drum, hub and half the twist beam"}
  ks: {value: 14000.0, unit: N/m, source: "assumed: wheel rate giving a 1.4 Hz rear ride frequency (front 1.2 Hz, usual flat-ride split)"}
  cs: {value: 800.0, unit: N s/m, source: "assumed: wheel damping giving about 0.25 of critical on the rear body mode"}
  kt: {value: 210000.0, unit: N/m, source: "assumed: same tyre as the front (Table 1)"}
  tyre: {value: linear, unit: "-", source: "as the front: linear (the paper's) or unilateral"}

kinematics:  # 3-D hard-point data not in the 2-D paper model (see docs/model.md)
  top_mount_x: {value: 0.0454, unit: m, source: "assumed: w behind q so that the static caster is 4.0 deg (paper Fig. 7: 3.9-4.1 deg)"}
  static_camber_deg: {value: 0.0, unit: deg, source: "assumed: static camber not given; the model gives its change"}

sensors:  # the paper's 7 accelerometers and 2 displacement sensors (Section 3.2); positions assumed
  acc_strut_fl: {x: {value: 0.0454, unit: m, source: "assumed: FL strut top"}, y: {value: 0.530, unit: m, source: "assumed: FL strut top"}}
  acc_strut_fr: {x: {value: 0.0454, unit: m, source: "assumed: FR strut top"}, y: {value: -0.530, unit: m, source: "assumed: FR strut top"}}
  acc_shock_rl: {x: {value: 2.55, unit: m, source: "assumed: RL shock top, 80 mm ahead of the axle"}, y: {value: 0.50, unit: m, source: "assumed"}}
  acc_shock_rr: {x: {value: 2.55, unit: m, source: "assumed: RR shock top, 80 mm ahead of the axle"}, y: {value: -0.50, unit: m, source: "assumed"}}
  acc_seat: {x: {value: 1.30, unit: m, source: "assumed: floor under the driver's seat (left-hand drive)"}, y: {value: 0.37, unit: m, source: "assumed"}}
  acc_cg: {x: {value: 0.9724, unit: m, source: "Table 1 CG"}, y: {value: 0.0111, unit: m, source: "Table 1 CG"}}
  acc_hub_fl: {x: {value: 0.0, unit: m, source: "FL wheel centre"}, y: {value: 0.733, unit: m, source: "half front track"}, body: unsprung, corner: FL}
  disp_strut_fl: {x: {value: 0.0454, unit: m, source: "assumed: along the FL strut"}, y: {value: 0.530, unit: m, source: "assumed"}, corner: FL, quantity: displacement}
  disp_strut_fr: {x: {value: 0.0454, unit: m, source: "assumed: along the FR strut"}, y: {value: -0.530, unit: m, source: "assumed"}, corner: FR, quantity: displacement}

multibody:   # the open multibody twin of the front-left corner (rig_sim/multibody, docs/validation.md)
  # Corner frame of rig_sim/model/kinematics.py: origin at the arm pivot o, x rearward, y outboard, z up; static
  # equilibrium. q, s and w are derived from Table 1 (front: A, B, C, alpha, theta0) and kinematics.top_mount_x;
  # the loader checks them against those to 1e-6 m / 1e-6 rad, so a changed Table 1 value names the point to move.
  hard_points:
    o: {value: [0.0, 0.0, 0.0], unit: m, source: "lower-arm pivot o, the origin (Fig. 6)"}
    arm_axis: {value: [1.0, 0.0, 0.0], unit: "1", source: "assumed: pivot axis longitudinal (the 2-D model's hinge; no anti-dive)"}
    q: {value: [0.0, 0.3095752, -0.0162241], unit: m, source: "derived: lower ball joint, C (cos theta0, -sin theta0), Table 1"}
    s: {value: [0.0, 0.2616409, -0.0137120], unit: m, source: "derived: strut axis meets the arm B from o, B (cos theta0, -sin theta0), Table 1 (the modified model's p); fixed in the knuckle"}
    w: {value: [0.0454, 0.1813694, 0.6325102], unit: m, source: "derived: top mount, A (cos alpha, sin alpha), Table 1; x = kinematics.top_mount_x (4.0 deg caster)"}
    wheel_centre: {value: [0.0, 0.3845752, 0.0837759], unit: m, source: "assumed: wheel plane 75 mm outboard of q (as body.front_strut_y), centre 100 mm above q"}
    contact: {value: [0.0, 0.3845752, -0.2272241], unit: m, source: "assumed: tyre 185/65 R15, loaded radius 0.311 m below the wheel centre"}
  bodies:   # the paper's mu = 22.5 kg split into arm + knuckle assembly; the rod is taken from ms
    arm:
      mass: {value: 3.0, unit: kg, source: "assumed: pressed-steel lower arm with bushings"}
      cg: {value: [0.0, 0.1547876, -0.0081121], unit: m, source: "assumed: mid-way o-q"}
      inertia: {value: [0.024, 0.002, 0.024], unit: kg m^2, source: "assumed: slender 0.31 m bar about its cg (x, y, z)"}
    knuckle:
      mass: {value: 19.5, unit: kg, source: "assumed: mu - arm: knuckle, hub, brake, wheel, tyre, strut tube"}
      cg: {value: [0.0, 0.3645752, 0.0837759], unit: m, source: "assumed: 20 mm inboard of the wheel centre"}
      inertia: {value: [0.65, 0.95, 0.65], unit: kg m^2, source: "assumed: wheel + tyre (spin 0.95, diametral 0.65) about the cg"}
    rod:
      mass: {value: 1.0, unit: kg, source: "assumed: piston rod, upper spring seat, top-mount bearing (taken from ms)"}
      cg: {value: [0.0227, 0.2215052, 0.3093991], unit: m, source: "assumed: mid-way s-w"}
      inertia: {value: [0.013, 0.013, 0.0002], unit: kg m^2, source: "assumed: 0.4 m rod about its cg"}
  limits:
    strut_compression: {value: 0.080, unit: m, source: "assumed: bump-stop contact 80 mm of strut compression from static"}
    strut_extension: {value: 0.090, unit: m, source: "assumed: rebound stop 90 mm of strut extension from static"}
