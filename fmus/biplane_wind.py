"""FMU script of the wind: turbulence (von Karman / Dryden), mean wind, gust and the drag force and
moment (``components.wind.Wind``).
"""
import biplane_fmu_support
import components.wind


class BiplaneWind(biplane_fmu_support.BlockSlave):
    block_class = components.wind.Wind
