"""vicopt: guaranteed-passive variable impedance control profiles.

The package is organised around one value, :class:`vicopt.profile.Profile` (sample times and,
per axis, stiffness k(t), damping d(t) and the constant mass), which every part makes, judges,
runs or writes:

Layers (a module imports only from its own room and the layers before it; ``tests/test_layers.py``):

0. foundation, the top-level modules: :mod:`vicopt.problem` (problem files, with the simulation
   sections in :mod:`vicopt.simspec`), :mod:`vicopt.profile` and :mod:`vicopt.profile_io`,
   :mod:`vicopt.conditions` (the checker), :mod:`vicopt.storage`, :mod:`vicopt.metrics`,
   :mod:`vicopt.errors`;
1. methods: :mod:`vicopt.filters` (online), :mod:`vicopt.designer` (offline),
   :mod:`vicopt.baselines` (energy tank), :mod:`vicopt.analysis` (LTI models);
2. closed loops: :mod:`vicopt.sim` (the 1-D loop and the iiwa 14 loop);
3. outputs: :mod:`vicopt.export`, :mod:`vicopt.reports`, :mod:`vicopt.sweep`;
4. :mod:`vicopt.cli`, the ``vicopt`` command.
"""

__version__ = "0.1.0"
