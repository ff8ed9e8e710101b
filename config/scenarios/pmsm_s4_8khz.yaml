# PMSM scenario S4 at the chapter's own rate over ROS 2: the plant simulator and the controller in one composed
# loop (docs/interfaces.md, "Execution modes") at tau = 125 us with the chapter's gains (scheme_a_robust),
# on the wall clock.
# Everything else, criteria included, is pmsm_s4.yaml's.  docs/performance.md has the measured timing.
extends: pmsm_s4.yaml
name: pmsm_s4_8khz
description: "scheme A, robust gains, nominal and 8 R/L/B corners; composed loop at 8 kHz"
ros: {execution: composed, tau: 1.25e-4, gains: scheme_a_robust}
