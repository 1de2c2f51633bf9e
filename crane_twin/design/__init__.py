"""Design studies: variants of the parameter file, designs of experiments, results.

This layer knows no ROS; it runs the in-process ``simulate`` path. Modules,
each with one job (arrows point down to ``model`` and ``comfort``):

- ``specs``: the SPEC grammar of ``--vary PATH=SPEC`` (lists, ranges, factors).
- ``variants``: dotted paths to the numeric leaves of ``config/crane.yaml`` and
  the case axes; a variant resolved through the file's own validation.
- ``designs``: full grid or seeded Latin hypercube over the axes; the sweep's
  option table.
- ``record``: one (variant, case) simulated and evaluated to one flat result row.
- ``store``: the results keyed by content hash, written atomically, resumable.
- ``sweep``: the plan of a sweep and its run through an executor.
- ``report``: ``sweep.md`` and a self-contained ``sweep.html``.
- ``convergence``: the half-step convergence guard.
- ``optimize``: the optimiser.

Nothing is imported here, so that importing one module does not load the
others (and the compiled kernel only loads when a run starts).
"""
