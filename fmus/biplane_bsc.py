"""FMU script of the backstepping controller BSC (eqs. 25-30) (``components.controllers.BSC``)."""
import biplane_fmu_support
import components.controllers


class BiplaneBSC(biplane_fmu_support.BlockSlave):
    block_class = components.controllers.BSC
