"""FMU script of the plant: the 12-state biplane quadrotor (``components.plant.Plant``)."""
import biplane_fmu_support
import components.plant


class BiplanePlant(biplane_fmu_support.BlockSlave):
    block_class = components.plant.Plant
