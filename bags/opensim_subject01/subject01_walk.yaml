# written by exo import opensim
#   IK subject01_walk_IK.mot, GRF subject01_walk_grf.mot, loads subject01_walk_grf.xml, model subject01.osim
subject:
  mass: 72.6
  height: 1.74703684
  segments:
    hat: {length: 0.762986851, mass: 44.4436259, com: 0.5, inertia: 3.18137225}
    thigh: {length: 0.454133026, mass: 8.98403823, com: 0.429430116, inertia: 0.179501, com_x: 0.00221708}
    shank: {length: 0.425065, mass: 3.5810009, com: 0.43418536, inertia: 0.0482301}
    foot: {length: 0.161212794, mass: 1.51314794, com: 0.397913232, inertia: 0.00844859927}
  foot: {heel_x: -0.0543288, toe_x: 0.154291062, sole_z: -0.0467315}
  hip_separation: 0.1711048
  knee: osim
  knee_path:
    tilt: 0.0113680787
    angle_x: [-2.10576808, -1.53282808, -0.501546079, -0.348763079, -0.208712079, 0.163164921, 0.337697921,
      0.686763921, 1.03583192, 1.38489192, 1.73396192, 2.08303192]
    x: [-0.000860501216, -0.00107274062, -0.00123220698, -0.00107274062, -0.000834114696, 0.00160606478,
      0.00401526878, 0.00759465758, 0.00986619278, 0.00987766518, 0.00721606838, 0.00149134078]
    angle_z: [-2.10576808, -0.170517079, 0.163164921, 0.337697921, 0.512230921, 1.21036192, 2.08303192]
    z: [-0.000203358162, 0.000641010478, -0.000891702162, -0.00203894216, -0.00364507816, -0.0141996862,
      -0.0307199422]
forceplates:
  right:
    position: [0.0, 0.0, 0.0]
    foot: foot_r
    threshold: 0.0
  left:
    position: [0.0, 0.0, 0.0]
    foot: foot_l
    threshold: 0.0
kinematics: {source: joint_states, filter: butterworth, cutoff_hz: 6.0, order: 6}
grf: {source: plates}
