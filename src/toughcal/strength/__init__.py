"""Tensile-strength fields: the rules and their registry (:mod:`.rules`), the calibrated relation
with its packaged data (:mod:`.relation`), the per-element geometric correction
(:mod:`.correction`) and strength files (:mod:`.files`).
"""
