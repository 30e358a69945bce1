"""Baseline controllers that vary the impedance without a storage-function certificate of the
profile: the energy tank (:mod:`.tank`, Ferraguti et al. 2013).

Layer: methods (imports only the foundation: problem, profile, errors).
"""
