"""FMU script of the backstepping controller BSC (eqs. 25-30) (``components.controllers.BSC``)."""
# Modules, not classes, are imported: pythonfmu 0.7 executes this script again for every
# instantiation and leaks the MRO of each class it finds in the script's namespace.
import biplane_fmu_support
import components.controllers


class BiplaneBSC(biplane_fmu_support.BlockSlave):
    block_class = components.controllers.BSC
