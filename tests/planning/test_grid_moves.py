"""Map loaders and the shared move rules (neighbourhood, corner cutting, turns)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bcaca_mav.errors import ConfigError
from bcaca_mav.grid import from_rows, load_map_file, load_matrix, load_movingai
from bcaca_mav.planning.moves import (
    DIRECTIONS,
    NO_HEADING,
    MoveRules,
    allowed_turns,
    heading_of,
    move_mask,
    path_length,
    path_turns,
    path_violation,
    turn_steps,
)

from .support import BUNDLED_MAPS, DATA

# ---------------------------------------------------------------- loaders


def write_movingai(path, rows):
    body = "\n".join(rows)
    path.write_text(f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n{body}\n")
    return path


def test_movingai_terrain_characters(tmp_path):
    # As the benchmark counts them: ground and swamp passable; out of bounds, trees, water blocked.
    grid = load_movingai(write_movingai(tmp_path / "t.map", [".G@OTWS", "......."]))
    assert grid.free.tolist() == [[True, True, False, False, False, False, True], [True] * 7]
    assert grid.name == "t"


@pytest.mark.parametrize(("name", "shape", "blocked"), [
    ("classic_g20.map", (20, 20), 118),
    ("turnpenalty_g20.map", (20, 20), 112),
])
def test_bundled_maps_match_the_data_readme(name, shape, blocked):
    grid = load_map_file(BUNDLED_MAPS / name)
    assert grid.shape == shape
    assert int((~grid.free).sum()) == blocked


def test_arena_map_loads():
    grid = load_movingai(DATA / "arena.map")
    assert grid.shape == (49, 49)


@pytest.mark.parametrize(("text", "needle"), [
    ("type octile\nheight 2\nwidth 3\nmap\n...\n", "height 2 but 1 rows"),
    ("type octile\nheight 1\nwidth 3\nmap\n..\n", "width 3"),
    ("type octile\nwidth 3\nmap\n...\n", "lacks 'height'"),
    ("type octile\nheight 1\nwidth 3\n", "no 'map' line"),
])
def test_movingai_malformed_names_the_problem(tmp_path, text, needle):
    path = tmp_path / "bad.map"
    path.write_text(text)
    with pytest.raises(ConfigError, match=str(path.name)) as err:
        load_movingai(path)
    assert needle in str(err.value)


@pytest.mark.parametrize(("text", "one_is_free", "free"), [
    ("1 1 0\n0 1 1\n", True, [[1, 1, 0], [0, 1, 1]]),
    ("1 1 0\n0 1 1\n", False, [[0, 0, 1], [1, 0, 0]]),
    ("1,0,1\n1,1,1\n", True, [[1, 0, 1], [1, 1, 1]]),
    ("101\n\n111\n", True, [[1, 0, 1], [1, 1, 1]]),
], ids=["spaces-paper", "spaces-classic", "commas", "packed-blank-line"])
def test_matrix_conventions(tmp_path, text, one_is_free, free):
    path = tmp_path / "m.txt"
    path.write_text(text)
    assert load_matrix(path, one_is_free=one_is_free).free.astype(int).tolist() == free


def test_matrix_rejects_other_values(tmp_path):
    path = tmp_path / "m.txt"
    path.write_text("1 2\n1 1\n")
    with pytest.raises(ConfigError, match=r"m.txt:1: '2' is not 0 or 1"):
        load_matrix(path)


PGM_PIXELS = np.array([[255, 0, 200], [10, 128, 127]], dtype=np.uint8)
PGM_FREE = [[True, False, True], [False, True, False]]  # threshold 0.5 of 255


def test_pgm_p2(tmp_path):
    path = tmp_path / "g.pgm"
    body = "\n".join(" ".join(str(v) for v in row) for row in PGM_PIXELS)
    path.write_text(f"P2\n# a comment\n3 2\n255\n{body}\n")
    assert load_map_file(path).free.tolist() == PGM_FREE


def test_pgm_p5(tmp_path):
    path = tmp_path / "g.pgm"
    path.write_bytes(b"P5\n3 2\n255\n" + PGM_PIXELS.tobytes())
    assert load_map_file(path).free.tolist() == PGM_FREE


def test_pgm_threshold(tmp_path):
    path = tmp_path / "g.pgm"
    path.write_bytes(b"P5\n3 2\n255\n" + PGM_PIXELS.tobytes())
    assert load_map_file(path, threshold=0.9).free.tolist() == [[True, False, False],
                                                                 [False, False, False]]


def test_pgm_short_data(tmp_path):
    path = tmp_path / "g.pgm"
    path.write_bytes(b"P5\n3 2\n255\n" + b"\x00\x01")
    with pytest.raises(ConfigError, match="2 pixels, header says 6"):
        load_map_file(path)


@pytest.mark.parametrize(("rows", "kw", "free"), [
    ([".#", "G@"], {}, [[1, 0], [1, 0]]),
    (["10", "01"], {}, [[1, 0], [0, 1]]),
    (["10", "01"], {"one_is_free": False}, [[0, 1], [1, 0]]),
    ([[1, 0], [0, 1]], {}, [[1, 0], [0, 1]]),
    ([[1, 0], [0, 1]], {"one_is_free": False}, [[0, 1], [1, 0]]),
], ids=["chars", "digits", "digits-classic", "lists", "lists-classic"])
def test_inline_rows(rows, kw, free):
    assert from_rows(rows, **kw).free.astype(int).tolist() == free


@pytest.mark.parametrize(("rows", "needle"), [
    ([], "no rows"),
    (["..", "."], "same non-zero length"),
    ([[1, 2]], "is not 0 or 1"),
    ([[True, False]], "is not 0 or 1"),
    ([3], "must be a string or a list"),
])
def test_inline_rows_errors(rows, needle):
    with pytest.raises(ConfigError, match=needle):
        from_rows(rows)


def test_grid_is_read_only():
    grid = from_rows(["..", ".."])
    with pytest.raises(ValueError):
        grid.free[0, 0] = False


# ---------------------------------------------------------------- moves

CORNER = from_rows(["...",
                    ".#.",
                    "..."])


@pytest.mark.parametrize("corner_cutting", [False, True])
def test_corner_cutting_around_a_block(corner_cutting):
    # From (1, 0) the diagonals (0, 1) and (2, 1) pass the block's corner.
    mask = move_mask(CORNER, MoveRules(corner_cutting=corner_cutting))
    ne, se = DIRECTIONS.index((-1, 1)), DIRECTIONS.index((1, 1))
    assert bool(mask[1, 0, ne]) is corner_cutting
    assert bool(mask[1, 0, se]) is corner_cutting
    # No move ever enters the blocked cell or leaves it.
    assert not mask[1, 1].any()
    # Straight moves along the block are always allowed.
    assert mask[0, 0, DIRECTIONS.index((0, 1))]


def test_move_mask_stays_in_bounds():
    mask = move_mask(from_rows(["..", ".."]), MoveRules())
    assert [k for k in range(8) if mask[0, 0, k]] == [DIRECTIONS.index(d) for d in
                                                      [(0, 1), (1, 0), (1, 1)]]


@pytest.mark.parametrize(("max_turn_deg", "per_heading"), [(45, 3), (90, 5), (135, 7), (180, 8)])
def test_turn_table(max_turn_deg, per_heading):
    table = allowed_turns(MoveRules(max_turn_deg=max_turn_deg))
    assert table.shape == (9, 8)
    assert table[NO_HEADING].all()
    for h in range(8):
        assert table[h].sum() == per_heading
        assert table[h, h]
        for k in range(8):
            assert table[h, k] == (turn_steps(h, k) * 45 <= max_turn_deg)


@pytest.mark.parametrize(("a", "b", "steps"), [(0, 0, 0), (0, 1, 1), (0, 7, 1), (1, 5, 4),
                                               (2, 7, 3), (6, 0, 2)])
def test_turn_steps(a, b, steps):
    assert turn_steps(a, b) == turn_steps(b, a) == steps


def test_path_length_and_turns():
    path = [(0, 0), (0, 1), (1, 2), (2, 2), (2, 1)]
    assert path_length(path) == pytest.approx(3 + math.sqrt(2))
    # E, SE, S, W: three changes, the last one 90 degrees.
    assert path_turns(path) == (3, 90)
    # Against a start heading of N the first move E is a 90-degree turn too.
    assert path_turns(path, start_heading=2) == (4, 90)
    assert heading_of((2, 2), (2, 1)) == 4


OPEN = from_rows(["....",
                  ".#..",
                  "...."])


@pytest.mark.parametrize(("path", "rules", "needle"), [
    ([(0, 0), (0, 1), (0, 2)], MoveRules(), None),
    ([], MoveRules(), "empty path"),
    ([(1, 1)], MoveRules(), "start (1, 1) is not a free cell"),
    ([(0, 0), (0, 2)], MoveRules(), "not a move to an 8-neighbour"),
    ([(0, 0), (1, 1)], MoveRules(), "enters an obstacle"),
    ([(1, 0), (0, 1)], MoveRules(), "cuts its corner"),
    ([(1, 0), (0, 1)], MoveRules(corner_cutting=True), None),
    ([(0, 0), (0, 1), (0, 0)], MoveRules(max_turn_deg=135), "turns 180 degrees, limit 135"),
    ([(0, 0), (0, 1), (0, 0)], MoveRules(max_turn_deg=180), None),
    ([(0, 2), (0, 3), (1, 3)], MoveRules(max_turn_deg=45), "turns 90 degrees, limit 45"),
    ([(0, 2), (0, 3), (1, 3)], MoveRules(max_turn_deg=90), None),
    ([(0, 2), (0, 3)], MoveRules(max_turn_deg=90, start_heading=4), "turns 180 degrees"),
    ([(0, 2), (0, 3)], MoveRules(max_turn_deg=90, start_heading=2), None),
], ids=lambda v: repr(v) if isinstance(v, (str, type(None))) else None)
def test_path_violation(path, rules, needle):
    why = path_violation(OPEN, path, rules)
    if needle is None:
        assert why is None, f"{why}\n{OPEN.to_ascii(path)}"
    else:
        assert why is not None and needle in why, f"{why!r}\n{OPEN.to_ascii(path)}"


def test_to_ascii_marks_path_and_ends():
    assert OPEN.to_ascii([(0, 0), (0, 1), (0, 2)]) == "S*G.\n.#..\n...."


@pytest.mark.parametrize("max_turn_deg", [0, 30, 100, 225])
def test_move_rules_refuse_turn_limits_off_the_45_degree_steps(max_turn_deg):
    # 30 must not silently mean "straight on only".
    with pytest.raises(ConfigError, match="multiple of 45 in"):
        MoveRules(max_turn_deg=max_turn_deg)
