# Online decoupling estimator ([M], Mode B) for the injection run of
# config/scenarios/identification_pmsm.yaml: overrides of config/estimation/estimator.yaml (pmsm_dq).
# The machine of config/pmsm/params.yaml is salient (L_d = 27 mH, L_q = 3.4 mH): the anisotropic model.
known: {pole_pairs: 3}
pmsm: {isotropic: false}
initial: {R0: 3.0, L0: 0.03, Lq0: 0.004, Phi0: 0.3}
scale: {current: 10.0, voltage: 100.0, coupling: 1.0e3}
flux: {omega_n: 180.0}          # rad/s electrical: 3 pole pairs x the run's 60 rad/s
