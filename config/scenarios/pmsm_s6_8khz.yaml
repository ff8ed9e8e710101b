# PMSM scenario S6 at the chapter's own rate over ROS 2: the plant simulator and the controller in one composed
# loop (docs/interfaces.md, "Execution modes") at tau = 125 us with the chapter's gains (scheme_b_recommended),
# on the wall clock.
# Everything else, criteria included, is pmsm_s6.yaml's.  docs/performance.md has the measured timing.
extends: pmsm_s6.yaml
name: pmsm_s6_8khz
description: "scheme B, recommended gains, (a) measured i_d, (b) observer in the loop; composed loop at 8 kHz"
ros: {execution: composed, tau: 1.25e-4, gains: scheme_b_recommended}
