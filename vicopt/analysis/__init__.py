"""Analyses of a problem that produce no profile: frozen-time LTI models of the impedance
levels (:mod:`.lti`).

Layer: methods (imports only the foundation).
"""
