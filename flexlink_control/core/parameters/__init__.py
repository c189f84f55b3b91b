"""The parameters: each node's schema (``schema/``: type, default, unit, range, description; a
parameter's default is changed there) and the typed, validated configurations built from them
(``config``). Declaring and coercing a parameter is the base helper ``core/params.py``. Imports
the guards' and the laws' configuration types, the model and the base helpers; the builder above
(``assembly/``) turns a configuration into objects.
"""
