"""FMU script of the hybrid controller HC (ITSMC position, BSC attitude)
(``components.controllers.HC``).
"""
import biplane_fmu_support
import components.controllers


class BiplaneHC(biplane_fmu_support.BlockSlave):
    block_class = components.controllers.HC
