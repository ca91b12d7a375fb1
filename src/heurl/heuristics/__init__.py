"""Heuristics: potentials, the shaping terms built from them, and how they are corrupted."""

from heurl.heuristics.corruption import corrupt
from heurl.heuristics.params import HeuristicParams
from heurl.heuristics.path_potential import path_potential_table, path_shaping
from heurl.heuristics.shaping import PotentialShaping

__all__ = ["HeuristicParams", "PotentialShaping", "corrupt", "path_potential_table", "path_shaping"]
