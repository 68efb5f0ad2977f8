"""Re-planning from a flying layout: the fitness-vs-moves front (:mod:`.replan`), its exact
form for small n (:mod:`.replan_exact`), docking sequences (:mod:`.docking`), re-planning
around dead modules (:mod:`.fault_replan`) and the report (:mod:`.report`).
"""
