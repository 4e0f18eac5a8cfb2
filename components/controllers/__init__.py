"""The five controllers of the paper as Blocks: BSC, ITSMC, HC, ABSC and AHC.

Each is one position law (:mod:`.position`) plus one attitude law (:mod:`.attitude`) over the
shared parts in :mod:`.common` (the scalar BSC and ITSMC error laws, the desired attitude and the
command filter); :mod:`.assembled` puts them together. Inputs: the estimates ``zeta1``, ``zeta2``,
the disturbance estimates ``dhat`` and the reference ``pos``, ``vel``, ``acc``, ``yaw``; outputs:
``cmd`` (T, L, M, N), ``att_des`` and ``lambda_hat``.
"""
from __future__ import annotations

from .assembled import (
                        ABSC,
                        AHC,
                        BSC,
                        HC,
                        ITSMC,
                        ABSCParams,
                        AHCParams,
                        BSCParams,
                        ControllerBlock,
                        HCParams,
                        ITSMCParams,
)

__all__ = ["ABSC", "AHC", "BSC", "HC", "ITSMC", "ABSCParams", "AHCParams",
           "BSCParams", "ControllerBlock", "HCParams", "ITSMCParams"]
