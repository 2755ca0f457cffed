"""Front ends of the quadrotor study on the co-simulation engine (:mod:`orchestrator`):
the paper's metrics (:mod:`studies.metrics`), its figures (:mod:`studies.plots`),
``reproduce`` and ``compare`` (:mod:`studies.study`) and their sub-commands
(:mod:`studies.commands`). The engine never imports this package; its command line
adds these sub-commands through :data:`orchestrator.cli.FRONT_ENDS`.
"""
