"""Occupancy grids and their loaders.

A `GridMap` holds an immutable numpy bool array ``free`` of shape (rows, cols),
indexed (row, col), row 0 at the top; True means the cell can be flown through.

Loaders: Moving AI ``.map`` (and its ``.scen`` scenario lists), a 0/1 text
matrix, a gray image (PGM, or PNG with the ``plot`` extra), and rows given
inline (strings or 0/1 lists).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bcaca_mav.errors import ConfigError, shown
from bcaca_mav.textfile import read_text

Cell = tuple[int, int]

#: Moving AI terrain characters that can be traversed, as the benchmark counts
#: them: ground (``.``, ``G``) and swamp (``S``); trees (``T``), water (``W``)
#: and out of bounds (``@``, ``O``) block. The published optimal lengths of the
#: Warcraft III maps run through swamp.
MOVINGAI_PASSABLE = frozenset(".GS")


@dataclass(frozen=True, eq=False)
class GridMap:
    """Occupancy grid. ``free``: bool array (rows, cols), True = free, read-only."""

    free: np.ndarray
    name: str = ""

    def __post_init__(self) -> None:
        arr = np.array(self.free, dtype=bool, copy=True)
        if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
            raise ConfigError(f"{self.name or 'map'}: a grid must be 2-D and non-empty, got shape {arr.shape}")
        arr.setflags(write=False)
        object.__setattr__(self, "free", arr)

    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape  # type: ignore[return-value]

    @property
    def rows(self) -> int:
        return self.free.shape[0]

    @property
    def cols(self) -> int:
        return self.free.shape[1]

    def in_bounds(self, cell: Cell) -> bool:
        r, c = cell
        return 0 <= r < self.rows and 0 <= c < self.cols

    def is_free(self, cell: Cell) -> bool:
        return self.in_bounds(cell) and bool(self.free[cell])

    def __eq__(self, other: object) -> bool:
        return isinstance(other, GridMap) and np.array_equal(self.free, other.free)

    def __hash__(self) -> int:
        return hash((self.free.shape, self.free.tobytes()))

    def to_ascii(self, path: Sequence[Cell] = (), start: Cell | None = None,
                 goal: Cell | None = None) -> str:
        """The map as text: ``#`` obstacle, ``.`` free, ``*`` path, ``S``/``G`` ends."""
        canvas = np.where(self.free, ".", "#").astype("<U1")
        for cell in path:
            canvas[cell] = "*"
        if path:
            start = start or path[0]
            goal = goal or path[-1]
        if start is not None:
            canvas[start] = "S"
        if goal is not None:
            canvas[goal] = "G"
        return "\n".join("".join(row) for row in canvas)


def from_rows(rows: Sequence[object], *, name: str = "map", one_is_free: bool = True) -> GridMap:
    """Rows inline: strings of ``.``/``#`` (or Moving AI characters, or 0/1
    digits), or lists of 0/1. For 0/1, ``one_is_free`` picks the convention."""
    if not rows:
        raise ConfigError(f"{name}: no rows; give a list of strings or of 0/1 lists")
    parsed: list[list[bool]] = []
    for i, row in enumerate(rows):
        if isinstance(row, str):
            parsed.append([_char_is_free(ch, one_is_free) for ch in row.strip()])
        elif isinstance(row, (list, tuple)):
            cells = []
            for j, v in enumerate(row):
                if v not in (0, 1) or isinstance(v, bool):
                    raise ConfigError(f"{name}[{i}][{j}]: {shown(v)} is not 0 or 1")
                cells.append(bool(v) == one_is_free)
            parsed.append(cells)
        else:
            raise ConfigError(f"{name}[{i}]: a row must be a string or a list of 0/1, got {type(row).__name__}")
    widths = {len(r) for r in parsed}
    if len(widths) != 1 or 0 in widths:
        raise ConfigError(f"{name}: rows must all have the same non-zero length, got lengths {sorted(widths)}")
    return GridMap(np.array(parsed, dtype=bool), name=name)


def _char_is_free(ch: str, one_is_free: bool) -> bool:
    if ch in "01":
        return (ch == "1") == one_is_free
    return ch in MOVINGAI_PASSABLE


def load_movingai(path: str | Path) -> GridMap:
    """Moving AI ``.map``: ``type``, ``height H``, ``width W``, ``map``, then H rows of W chars."""
    path = Path(path)
    lines = read_text(path, "map").splitlines()
    header: dict[str, str] = {}
    i = 0
    while i < len(lines) and lines[i].strip().lower() != "map":
        parts = lines[i].split()
        if len(parts) == 2:
            header[parts[0].lower()] = parts[1]
        elif lines[i].strip():
            raise ConfigError(f"{path}:{i + 1}: expected a header line 'type|height|width VALUE' or 'map'")
        i += 1
    if i == len(lines):
        raise ConfigError(f"{path}: no 'map' line; a Moving AI map has 'type', 'height', 'width', 'map' then the rows")
    try:
        height, width = int(header["height"]), int(header["width"])
    except KeyError as e:
        raise ConfigError(f"{path}: header lacks '{e.args[0]}'") from None
    except ValueError:
        raise ConfigError(f"{path}: height and width must be whole numbers") from None
    if height <= 0 or width <= 0:
        raise ConfigError(f"{path}: height and width must be > 0, got {height}x{width}")
    body = [ln.rstrip("\r\n") for ln in lines[i + 1:]]
    while body and not body[-1].strip():
        body.pop()
    if len(body) != height:
        raise ConfigError(f"{path}: header says height {height} but {len(body)} rows follow")
    for j, row in enumerate(body):
        if len(row) != width:
            raise ConfigError(f"{path}:{i + 2 + j}: row has {len(row)} characters, header says width {width}")
    free = np.array([[ch in MOVINGAI_PASSABLE for ch in row] for row in body], dtype=bool)
    return GridMap(free, name=path.stem)


@dataclass(frozen=True)
class Scenario:
    """One Moving AI scenario: start and goal cells (row, col) on the named map,
    and the published optimal length in cells (octile, no corner cutting, no
    turn limit; rounded to 2 decimals in the files). bucket: the file's length
    class (the optimal length // 4)."""

    bucket: int
    map_name: str
    start: Cell
    goal: Cell
    optimal_length_cells: float


def load_movingai_scenarios(path: str | Path) -> tuple[Scenario, ...]:
    """Moving AI ``.scen`` (version 1): after the ``version`` line, one scenario a
    line, whitespace separated: bucket, map, width, height, start x, start y,
    goal x, goal y, optimal length; x is the column, y the row."""
    path = Path(path)
    out: list[Scenario] = []
    for n, line in enumerate(read_text(path, "scenario").splitlines(), start=1):
        fields = line.split()
        if not fields or fields[0].lower() == "version":
            continue
        if len(fields) != 9:
            raise ConfigError(f"{path}:{n}: expected 9 fields (bucket map width height sx sy gx gy length), got {len(fields)}")
        try:
            bucket, sx, sy, gx, gy = (int(fields[i]) for i in (0, 4, 5, 6, 7))
            optimum = float(fields[8])
        except ValueError:
            raise ConfigError(f"{path}:{n}: bucket and coordinates must be whole numbers, the length a number") from None
        out.append(Scenario(bucket, Path(fields[1]).name, (sy, sx), (gy, gx), optimum))
    return tuple(out)


def load_matrix(path: str | Path, *, one_is_free: bool = True) -> GridMap:
    """A text matrix of 0/1 separated by spaces, commas or nothing.
    ``one_is_free=True`` is the paper's convention; False is the classic ACO code's."""
    path = Path(path)
    rows: list[list[bool]] = []
    for n, line in enumerate(read_text(path, "map").splitlines(), start=1):
        tokens = line.replace(",", " ").split()
        if len(tokens) == 1 and len(tokens[0]) > 1:
            tokens = list(tokens[0])
        if not tokens:
            continue
        if any(t not in ("0", "1") for t in tokens):
            bad = next(t for t in tokens if t not in ("0", "1"))
            raise ConfigError(f"{path}:{n}: {shown(bad)} is not 0 or 1")
        rows.append([(t == "1") == one_is_free for t in tokens])
    if not rows:
        raise ConfigError(f"{path}: empty matrix")
    if len({len(r) for r in rows}) != 1:
        raise ConfigError(f"{path}: rows have different lengths {sorted({len(r) for r in rows})}")
    return GridMap(np.array(rows, dtype=bool), name=path.stem)


def load_image(path: str | Path, *, threshold: float = 0.5) -> GridMap:
    """A gray image: cells brighter than ``threshold`` (0..1 of full scale) are free.
    PGM (P2/P5) is read directly; PNG needs matplotlib (the ``plot`` extra)."""
    path = Path(path)
    if not 0.0 <= threshold <= 1.0:
        raise ConfigError(f"{path}: threshold must be within 0..1, got {threshold}")
    suffix = path.suffix.lower()
    if suffix == ".pgm":
        gray = _read_pgm(path)
    elif suffix == ".png":
        try:
            import matplotlib.image as mpimg
        except ImportError:
            raise ConfigError(f"{path}: reading PNG needs matplotlib: pip install 'bcaca-mav[plot]'") from None
        try:
            img = np.asarray(mpimg.imread(path), dtype=float)
        except (OSError, ValueError, SyntaxError) as e:
            raise ConfigError(f"{path}: not a readable PNG ({e})") from None
        if img.ndim == 3:
            img = img[..., :3].mean(axis=2)
        gray = img if img.max() <= 1.0 else img / 255.0
    else:
        raise ConfigError(f"{path}: image maps must be .pgm or .png")
    return GridMap(gray > threshold, name=path.stem)


def _read_pgm(path: Path) -> np.ndarray:
    try:
        data = path.read_bytes()
    except OSError as e:
        raise ConfigError(f"{path}: cannot read ({e.strerror})") from None
    tokens: list[bytes] = []
    pos = 0
    # Header: magic, width, height, maxval, separated by whitespace, '#' comments allowed.
    while len(tokens) < 4 and pos < len(data):
        if data[pos:pos + 1] == b"#":
            pos = data.find(b"\n", pos)
            pos = len(data) if pos < 0 else pos + 1
        elif data[pos:pos + 1].isspace():
            pos += 1
        else:
            end = pos
            while end < len(data) and not data[end:end + 1].isspace():
                end += 1
            tokens.append(data[pos:end])
            pos = end
    if len(tokens) < 4 or tokens[0] not in (b"P2", b"P5"):
        raise ConfigError(f"{path}: not a PGM file (expected P2 or P5 header)")
    try:
        width, height, maxval = (int(t) for t in tokens[1:4])
    except ValueError:
        raise ConfigError(f"{path}: PGM header width/height/maxval must be integers") from None
    if width <= 0 or height <= 0 or not 0 < maxval < 65536:
        raise ConfigError(f"{path}: PGM size {width}x{height} or maxval {maxval} out of range")
    if tokens[0] == b"P5":
        dtype = np.dtype(np.uint8) if maxval < 256 else np.dtype(">u2")
        body = data[pos + 1:]
        raw = np.frombuffer(body[: len(body) - len(body) % dtype.itemsize], dtype=dtype)  # a torn last pixel is missing
    else:
        try:
            raw = np.array(data[pos:].split(), dtype=np.int64)
        except ValueError:
            raise ConfigError(f"{path}: PGM pixel values must be integers") from None
    if raw.size < width * height:
        raise ConfigError(f"{path}: PGM has {raw.size} pixels, header says {width * height}")
    return raw[: width * height].reshape(height, width).astype(float) / maxval


def load_map_file(path: str | Path, *, one_is_free: bool = True, threshold: float = 0.5) -> GridMap:
    """Load by file ending: ``.map`` Moving AI, ``.pgm``/``.png`` image, else a 0/1 matrix."""
    suffix = Path(path).suffix.lower()
    if suffix == ".map":
        return load_movingai(path)
    if suffix in (".pgm", ".png"):
        return load_image(path, threshold=threshold)
    return load_matrix(path, one_is_free=one_is_free)
