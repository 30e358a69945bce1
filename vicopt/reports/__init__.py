"""Outputs for people: figures (:mod:`.plots`).

Layer: outputs (imports the foundation, the methods and the closed loops; nothing imports it
but the CLI).
"""
