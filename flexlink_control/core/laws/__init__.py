"""The control laws, one ``reset`` / ``step`` interface (``protocols``): FO-SMC
(``controller``), the baselines tuned as carefully (``baselines``), the excitation for
identification (``excitation``). Imports the design and the base helpers; the guards wrap a law
(``guards/``), the registry builds one from a configuration (``assembly/registry.py``).
"""
