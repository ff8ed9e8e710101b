# PMSM scenario S3A at the chapter's own rate over ROS 2: the plant simulator and the controller in one composed
# loop (docs/interfaces.md, "Execution modes") at tau = 125 us with the chapter's gains (scheme_a_chapter), on the
# wall clock.  Everything else, criteria included, is pmsm_s3a.yaml's.  docs/performance.md has the measured timing.
extends: pmsm_s3a.yaml
name: pmsm_s3a_8khz
description: "scheme A, chapter gains, 2 N m trapezoid load, feed-forward off; composed loop at 8 kHz"
ros: {execution: composed, tau: 1.25e-4, gains: scheme_a_chapter}
