"""Shared pythonfmu wrapper of the biplane FMUs (bundled into every FMU).

:class:`BlockSlave` turns any ``components`` Block into an FMI 2.0 co-simulation slave; each FMU
script in ``fmus/`` subclasses it and sets ``block_class``. :mod:`.variables` lists the FMI
variables of a block (also used for the documentation page), :mod:`.initial` finds which outputs
are calculated at initialisation and what they depend on, :mod:`.stamp` checks that the FMU
runs the ``components`` it was built from.
:mod:`.binding` is what the FMU's native binary calls.

This package is copied into each FMU's ``resources/`` and imported there as the top-level
``biplane_fmu_support``.
"""
from .slave import BlockSlave, InitializationError, building
from .stamp import STAMP_NAME, StampMismatch, check_stamp, tree_digest
from .variables import VarSpec, variable_specs

__all__ = ["BlockSlave", "InitializationError", "building", "STAMP_NAME",
           "StampMismatch", "check_stamp", "tree_digest", "VarSpec", "variable_specs"]
