"""FMU script of the adaptive hybrid controller AHC (eqs. 49-56) (``components.controllers.AHC``).
"""
import biplane_fmu_support
import components.controllers


class BiplaneAHC(biplane_fmu_support.BlockSlave):
    block_class = components.controllers.AHC
