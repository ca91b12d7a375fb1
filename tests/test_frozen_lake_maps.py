"""Built-in maps, their heuristic paths, and map validation."""

import pytest

import heurl.envs as envs
from heurl.envs.frozen_lake_maps import BUILTIN_MAPS, FL_A, shortest_route_moves, validate_desc, validate_path
from heurl.errors import ConfigError
from heurl.heuristics.path_potential import path_potential_table


def test_fl_a_edge_route_is_27_moves_and_shortest_is_25():
    start = next((r, c) for r, row in enumerate(FL_A.desc) for c, ch in enumerate(row) if ch == "S")
    assert shortest_route_moves(FL_A.desc, start) == 25
    path = FL_A.heuristic_path
    assert len(path) - 1 == 27
    assert all(FL_A.desc[r][c] != "H" for r, c in path)
    # the path is the left-then-bottom edge: it goes left first, then only down, then only right
    steps = [(b[0] - a[0], b[1] - a[1]) for a, b in zip(path, path[1:])]
    assert steps[0] == (0, -1)
    assert steps[1:14] == [(1, 0)] * 13 and steps[14:] == [(0, 1)] * 13


@pytest.mark.parametrize("name", list(BUILTIN_MAPS))
def test_builtin_maps_are_valid_with_28_cell_paths(name):
    layout = BUILTIN_MAPS[name]
    validate_desc(layout.desc)
    assert validate_path(layout.heuristic_path, layout.desc) == layout.heuristic_path
    assert len(layout.heuristic_path) == 28


def test_fl_b_keeps_both_route_lengths_and_fl_c_ties_them():
    assert shortest_route_moves(BUILTIN_MAPS["FL-B"].desc, (0, 1)) == 25
    assert sum(row.count("H") for row in BUILTIN_MAPS["FL-B"].desc) == 22
    assert shortest_route_moves(BUILTIN_MAPS["FL-C"].desc, (0, 0)) == 27
    assert BUILTIN_MAPS["FL-C"].shape == (14, 15)


def test_path_potential_rises_1_to_28_along_the_path_and_is_0_2_elsewhere():
    table = path_potential_table(FL_A.heuristic_path, 14, 14)
    for i, (r, c) in enumerate(FL_A.heuristic_path):
        assert table[r * 14 + c] == i + 1
    off = [table[i] for i in range(196) if divmod(i, 14) not in set(FL_A.heuristic_path)]
    assert len(off) == 196 - 28 and all(v == pytest.approx(0.2) for v in off)
    assert table[1] == 1 and table[195] == 28  # start cell 1, goal cell 195 (errors.md §2)


@pytest.mark.parametrize("desc, field, words", [
    (["SFF", "FF", "FFG"], "desc[1]", "row has 2 cells"),
    (["SFF", "FXF", "FFG"], "desc[1]", "unknown letter"),
    (["FFF", "FFF", "FFG"], "desc", "no start"),
    (["SFF", "FFF", "FFF"], "desc", "no goal"),
    (["SFH", "HHF", "FFG"], "desc", "no goal is reachable"),
    ("SFFG", "desc", "list of row strings"),
    ([], "desc", "no rows"),
])
def test_malformed_maps_fail_with_the_field_named(desc, field, words):
    with pytest.raises(ConfigError) as error:
        envs.make("FrozenLake", desc=desc)
    assert error.value.field == field and words in str(error.value)


@pytest.mark.parametrize("path, field, words", [
    ([(0, 0), (0, 2)], "heuristic.path[1]", "not next to"),
    ([(0, 0), (1, 0), (1, 1)], "heuristic.path[2]", "is a hole"),
    ([(0, 1), (0, 2), (1, 2), (2, 2)], "heuristic.path[0]", "not an S cell"),
    ([(0, 0), (0, 1), (0, 2)], "heuristic.path[2]", "not a G cell"),
    ([(0, 0), (0, 5)], "heuristic.path[1]", "outside"),
])
def test_bad_heuristic_paths_fail_with_the_cell_named(path, field, words):
    desc = ("SFF", "FHF", "FFG")
    with pytest.raises(ConfigError) as error:
        validate_path(path, desc)
    assert error.value.field == field and words in str(error.value)
