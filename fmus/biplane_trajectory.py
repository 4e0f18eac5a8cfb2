"""FMU script of the reference trajectory x_d, y_d, z_d, psi_d with first and second derivatives
(``components.trajectory.Trajectory``).
"""
import biplane_fmu_support
import components.trajectory


class BiplaneTrajectory(biplane_fmu_support.BlockSlave):
    block_class = components.trajectory.Trajectory
