"""FMU script of the adaptive backstepping controller ABSC (eqs. 41-48)
(``components.controllers.ABSC``).
"""
import biplane_fmu_support
import components.controllers


class BiplaneABSC(biplane_fmu_support.BlockSlave):
    block_class = components.controllers.ABSC
