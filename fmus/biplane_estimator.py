"""FMU script of the dual observer: six-channel ESO (eq. 2) and DO (eqs. 19-21)
(``components.estimator.Estimator``).
"""
# Modules, not classes, are imported: pythonfmu 0.7 executes this script again for every
# instantiation and leaks the MRO of each class it finds in the script's namespace.
import biplane_fmu_support
import components.estimator


class BiplaneEstimator(biplane_fmu_support.BlockSlave):
    block_class = components.estimator.Estimator
