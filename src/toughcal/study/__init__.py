"""The paper's study: plan (:mod:`.plan`), pieces (:mod:`.pieces`), scheduler (:mod:`.scheduler`),
live display (:mod:`.display`), report assembly (:mod:`.report`) and the entry point
:func:`toughcal.study.run.run_study`.
"""
