"""FMU script of the adaptive hybrid controller AHC (eqs. 49-56) (``components.controllers.AHC``).
"""
# Modules, not classes, are imported: pythonfmu 0.7 executes this script again for every
# instantiation and leaks the MRO of each class it finds in the script's namespace.
import biplane_fmu_support
import components.controllers


class BiplaneAHC(biplane_fmu_support.BlockSlave):
    block_class = components.controllers.AHC
