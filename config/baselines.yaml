# The baselines' parameters, each tuned for FO-SMC's objective and budget
# (docs/comparison.md):
#   python scripts/tune_baselines.py --budget 170 --seed 0   (341 s here)
#   python scripts/tune_baselines.py --budget 170 --seed 0 --laws plan_pd   (171 s here)
# objective: the worst time [s] to stay within 1 mrad of pi/4 on the regulation of the
# 5-mode truth at 0.9, 1.0, 1.1 x its frequencies, torque saturated at u_max
# (compare.objective).
#   pd: cost 187.0172 s (start 392.9970 s) after 898 evaluations, 3 Nelder-Mead restarts, seed 0
#   pd_zv: cost 6.8920 s (start 102.7186 s) after 646 evaluations, 3 Nelder-Mead restarts, seed 0
#   pd_zvd: cost 11.6020 s (start 82.8775 s) after 580 evaluations, 2 Nelder-Mead restarts, seed 0
#   lqg: cost 2.4930 s (start 2.9980 s) after 498 evaluations, 4 Nelder-Mead restarts, seed 0
#   plan_pd: cost 3.1920 s (start 70.7640 s) after 467 evaluations, 6 Nelder-Mead restarts, seed 0
baseline:
  ros__parameters:
    law: pd
    pd: {kp: 1.079939672643325e-13, kd: 0.011003098362400444, kt: 0.18758670766512442}
    pd_zv: {kp: 0.07271842653599224, kd: 0.19713804445719715, kt: 1.2400404633421053e-05, shaper_scale: 1.1277466213382672}
    pd_zvd: {kp: 0.23225453739013968, kd: 0.4469944131083775, kt: 0.027925144325878795, shaper_scale: 1.3895368242920751}
    lqg: {q_tip: 514.9702124762788, q_rate: 0.06500401998856002, q_modes: 0.0006742984277213586, w: 1.1576787694057471e-06,
      v: 1.629243524919386e-06, r: 1.0, integral: false, q_int: 0.0}
    plan_pd: {kp: 0.00014474574565028124, kd: 1.0119774140494933e-08, kt: 1.468976432681013e-07}
