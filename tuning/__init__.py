"""kitune.tuning: numbers from the model, one sub-package per concern.

``analysis`` (margins, root loci, maps, the python-control adapter), ``sampled`` (the loop on a
digital controller), ``design`` (requirements, the k_I optimiser, verification, robust
tuning), ``joint`` (the joint's own design: geometry, muscles, pressures), ``certify`` (proofs
over continuous boxes, regions of attraction), ``simulate`` (the plant and its runs),
``identify`` (logs and fits), ``studies`` (the paper's claims, the report's study). Each
sub-package's ``__init__`` lists its public names; the ``_name.py`` modules behind it are
private.
"""

__all__: list[str] = []
