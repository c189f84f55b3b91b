"""The core: no ROS, no plant, no plotting (test_architecture.py).

Its packages, each one concept, from the bottom up (a package imports only those below it and
the base helpers beside this file; test_architecture.py checks that no two folders import each
other):

* ``model/``: the arm's model (modes, state space, the actuator, the deflected link, the
  paper's numbers);
* ``design/``: the FO-SMC design (surface, functional observer, its conditions, the closed loop);
* ``laws/``: the control laws (FO-SMC, the baselines, the excitation) and their interface;
* ``guards/``: what stands between a law and the arm (the safe loop, the consistency monitor and
  its brake, the source lock, the loop's hold, the loop watch);
* ``planning/``: minimum-time moves and the references the laws track;
* ``parameters/``: the parameters' schema and the typed configurations;
* ``assembly/``: from a configuration to verified objects (the builder, the registry of laws, the
  re-planned move).

The base helpers every package uses are the modules beside this file: ``errors``,
``validation``, ``params`` (declaring and coercing parameters), ``jsonio``, ``resources``,
``telemetry``; they import none of the packages.
"""
