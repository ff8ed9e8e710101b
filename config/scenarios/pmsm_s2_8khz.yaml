# PMSM scenario S2 at the chapter's own rate over ROS 2: the plant simulator and the controller in one composed
# loop (docs/interfaces.md, "Execution modes") at tau = 125 us with the chapter's gains (scheme_a_chapter), on the
# wall clock.  Everything else, criteria included, is pmsm_s2.yaml's.  docs/performance.md has the measured timing.
extends: pmsm_s2.yaml
name: pmsm_s2_8khz
description: "scheme A, chapter gains, L_d/L_q/B corners; composed loop at 8 kHz"
ros: {execution: composed, tau: 1.25e-4, gains: scheme_a_chapter}
