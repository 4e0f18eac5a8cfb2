"""FMU script of the reference trajectory x_d, y_d, z_d, psi_d with first and second derivatives
(``components.trajectory.Trajectory``).
"""
# Modules, not classes, are imported: pythonfmu 0.7 executes this script again for every
# instantiation and leaks the MRO of each class it finds in the script's namespace.
import biplane_fmu_support
import components.trajectory


class BiplaneTrajectory(biplane_fmu_support.BlockSlave):
    block_class = components.trajectory.Trajectory
