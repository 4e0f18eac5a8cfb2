"""FMU script of the plant: the 12-state biplane quadrotor (``components.plant.Plant``)."""
# Modules, not classes, are imported: pythonfmu 0.7 executes this script again for every
# instantiation and leaks the MRO of each class it finds in the script's namespace.
import biplane_fmu_support
import components.plant


class BiplanePlant(biplane_fmu_support.BlockSlave):
    block_class = components.plant.Plant
