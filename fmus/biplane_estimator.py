"""FMU script of the dual observer: six-channel ESO (eq. 2) and DO (eqs. 19-21)
(``components.estimator.Estimator``).
"""
import biplane_fmu_support
import components.estimator


class BiplaneEstimator(biplane_fmu_support.BlockSlave):
    block_class = components.estimator.Estimator
