"""FMU script of the adaptive backstepping controller ABSC (eqs. 41-48)
(``components.controllers.ABSC``).
"""
# Modules, not classes, are imported: pythonfmu 0.7 executes this script again for every
# instantiation and leaks the MRO of each class it finds in the script's namespace.
import biplane_fmu_support
import components.controllers


class BiplaneABSC(biplane_fmu_support.BlockSlave):
    block_class = components.controllers.ABSC
