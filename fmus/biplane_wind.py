"""FMU script of the wind: turbulence (von Karman / Dryden), mean wind, gust and the drag force and
moment (``components.wind.Wind``).
"""
# Modules, not classes, are imported: pythonfmu 0.7 executes this script again for every
# instantiation and leaks the MRO of each class it finds in the script's namespace.
import biplane_fmu_support
import components.wind


class BiplaneWind(biplane_fmu_support.BlockSlave):
    block_class = components.wind.Wind
