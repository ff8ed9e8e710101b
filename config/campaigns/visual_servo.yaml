# Robustness campaign of the visual servo (docs/campaigns.md): S1's chapter gains and set-points with a camera
# roll the reconstruction does not know (calibration error), a gravity error of the plant (g of +-20 %) and a tip
# payload the controller does not model, and link lengths of the real arm (links 2 and 3, +-5 %) that differ from
# the nominal geometry the reconstruction of phi and the controller assume (ArmParams.with_link_scale).
system: visual_servo
scenario: visual_servo_s1
description: S1 with camera roll +-3 deg, gravity +-20 %, tip payload 0-50 g, link 2 and 3 lengths +-5 %
seed: 0
n: 200
chunk: 10
worst: 5
overrides:
  plant: {camera_roll_deg: 0.0, gravity_scale: 1.0, payload: 0.0, link_scale_l2: 1.0, link_scale_l3: 1.0}
  measurement: {mode: exact}                     # phi reconstructed from the (rolled) camera's features
parameters:
  plant.camera_roll_deg: {dist: uniform, low: -3.0, high: 3.0}      # deg
  plant.gravity_scale: {dist: uniform, low: 0.8, high: 1.2}
  plant.payload: {dist: uniform, low: 0.0, high: 0.05}              # kg
  plant.link_scale_l2: {dist: uniform, low: 0.95, high: 1.05}       # true/nominal length of link 2
  plant.link_scale_l3: {dist: uniform, low: 0.95, high: 1.05}       # true/nominal length of link 3
criteria:
  - {metric: settle, threshold_deg: 1.0, window: [0, 5], le: 3.0}
  - {metric: settle, threshold_deg: 1.0, window: [5, 15], le: 3.0}
  - {metric: abs_err_end, window: [0, 5], le: 0.5, note: "deg"}
  - {metric: abs_err_end, window: [5, 15], le: 0.5, note: "deg"}
