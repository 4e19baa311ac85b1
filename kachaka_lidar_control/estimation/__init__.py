"""Estimation: scan validation, the reference sector distances, classification of each sector.

Pure Python + numpy; never imports ROS.
"""

from kachaka_lidar_control.estimation.config import GeometryConfig
from kachaka_lidar_control.estimation.perception import (
    Estimator,
    Perception,
    SectorClass,
    SectorClasses,
    SectorCounts,
    perceive,
)
from kachaka_lidar_control.estimation.scan import MAX_RAYS, Scan, ScanRejection, validate_scan
from kachaka_lidar_control.estimation.sectors import SectorDistances, sector_minima

__all__ = [
    "MAX_RAYS",
    "Estimator",
    "GeometryConfig",
    "Perception",
    "Scan",
    "ScanRejection",
    "SectorClass",
    "SectorClasses",
    "SectorCounts",
    "SectorDistances",
    "perceive",
    "sector_minima",
    "validate_scan",
]
