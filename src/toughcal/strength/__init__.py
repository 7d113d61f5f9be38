"""Tensile-strength fields: the rules and their registry (:mod:`.rules`), the calibrated relation
with its packaged data (:mod:`.relation`), the per-element geometric correction
(:mod:`.correction`), strength files (:mod:`.files`) and the per-element rock of a layered plane
(:mod:`.rock`).
"""
