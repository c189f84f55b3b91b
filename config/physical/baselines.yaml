# The baselines' parameters, each tuned for FO-SMC's objective and budget
# (docs/comparison.md):
#   python scripts/tune_baselines.py --budget 170 --seed 0 --controller config/physical/fo_smc.yaml --plant config/physical/plant_sim.yaml --out config/physical/baselines.yaml   (342 s here)
#   python scripts/tune_baselines.py --budget 170 --seed 0 --laws plan_pd --controller config/physical/fo_smc.yaml --plant config/physical/plant_sim.yaml --out config/physical/baselines.yaml   (172 s here)
# objective: the worst time [s] to stay within 1 mrad of pi/4 on the regulation of the
# 5-mode truth at 0.9, 1.0, 1.1 x its frequencies, torque saturated at u_max
# (compare.objective).
#   pd: cost 3.9000 s (start 31.2488 s) after 589 evaluations, 6 Nelder-Mead restarts, seed 0
#   pd_zv: cost 2.7130 s (start 13.8051 s) after 468 evaluations, 4 Nelder-Mead restarts, seed 0
#   pd_zvd: cost 2.6670 s (start 12.7523 s) after 409 evaluations, 3 Nelder-Mead restarts, seed 0
#   lqg: cost 3.0650 s (start 3.3030 s) after 354 evaluations, 3 Nelder-Mead restarts, seed 0
#   plan_pd: cost 2.7400 s (start 11.5391 s) after 369 evaluations, 4 Nelder-Mead restarts, seed 0
baseline:
  ros__parameters:
    law: pd
    pd: {kp: 0.022520575261922016, kd: 0.8925354488975185, kt: 1.077243758610415}
    pd_zv: {kp: 1.2399679561474513, kd: 0.8896946817254509, kt: 0.14808908618132743, shaper_scale: 1.0297391783433802}
    pd_zvd: {kp: 1.3258486295818748, kd: 0.923148806483089, kt: 0.28946944762150567, shaper_scale: 1.0917347409642069}
    lqg: {q_tip: 398376.80461420666, q_rate: 0.07275321404937117, q_modes: 0.0011783155050666308, w: 7.78035192990774e-06,
      v: 0.00081844800185028, r: 1.0, integral: false, q_int: 0.0}
    plan_pd: {kp: 0.8249251562514509, kd: 0.735908795693887, kt: 0.13282586070955765}
