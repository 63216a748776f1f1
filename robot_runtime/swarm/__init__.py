"""The batched swarm simulator: configurations x repetitions x robots, and the paper's experiments.

``world`` holds the configuration, the seeds, the initial state and the plain step-by-step path
(the robots' own ``ChemotaxisController``); ``kernel`` is the compiled path built from the same
rule functions; ``experiments`` turns an experiment file into a sweep and statistics;
``reporting`` writes JSON, markdown and figures; ``distributed`` runs chunks on Dask; ``cli`` adds
the ``reproduce``, ``swarm`` and ``design`` commands.
"""
