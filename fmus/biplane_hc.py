"""FMU script of the hybrid controller HC (ITSMC position, BSC attitude)
(``components.controllers.HC``).
"""
# Modules, not classes, are imported: pythonfmu 0.7 executes this script again for every
# instantiation and leaks the MRO of each class it finds in the script's namespace.
import biplane_fmu_support
import components.controllers


class BiplaneHC(biplane_fmu_support.BlockSlave):
    block_class = components.controllers.HC
