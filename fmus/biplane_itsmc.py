"""FMU script of the integral terminal sliding-mode controller ITSMC (eqs. 31-40)
(``components.controllers.ITSMC``).
"""
# Modules, not classes, are imported: pythonfmu 0.7 executes this script again for every
# instantiation and leaks the MRO of each class it finds in the script's namespace.
import biplane_fmu_support
import components.controllers


class BiplaneITSMC(biplane_fmu_support.BlockSlave):
    block_class = components.controllers.ITSMC
