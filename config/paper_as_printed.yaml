# The paper's printed observer (section IV), exactly as printed, for n = 2.
# It is REFUSED: it violates conditions 2 and 4 of the paper's own theorem
# (see docs/paper.md).  Try:  flexlink design config/paper_as_printed.yaml
fo_smc:
  ros__parameters:
    model:
      source: table
      omega: [20.53, 55.88, 101.36, 177.66, 286.84]
      phi_prime_0: [32.8184, 10.4096, 6.1588, 3.8529, 2.4422]
      phi_tip: [0.3214, -1.6407, 2.4586, -2.3010, 2.1568]
      design_modes: 2
    surface:
      mode: given
      gamma: [6.3461, 1.8134, 4.1048, 0.8301, -0.0635, -0.1765]
      k1: 67.71
      k2: 0.001
    observer:
      time_domain: continuous
      order: 2
      disturbance: false
      N: [-0.5, 2.0, -2.0, -0.5]
      L: [1.0, 0.0, 0.0, 1.0]
      G: [216.8704, -10.7626, 0.1858, 0.0924]
      D: [-984.9503, 159.5181, 9.6574, -1.0438]
      H: [0.5678, -0.7321]
      T: [0.5882, -0.1581, -0.0039, 0.0969, -0.0004, 0.0005, -0.3529, -0.1216, -0.0181, 0.3183, -0.0788, -0.0033]
