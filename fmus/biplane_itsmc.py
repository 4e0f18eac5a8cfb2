"""FMU script of the integral terminal sliding-mode controller ITSMC (eqs. 31-40)
(``components.controllers.ITSMC``).
"""
import biplane_fmu_support
import components.controllers


class BiplaneITSMC(biplane_fmu_support.BlockSlave):
    block_class = components.controllers.ITSMC
