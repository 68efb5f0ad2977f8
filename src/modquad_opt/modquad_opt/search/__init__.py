"""The optimizers: their contract (:mod:`.optimizer`), the table of methods (:mod:`.registry`),
the paper's GA, the exhaustive baseline and the default iterated local search.
"""
