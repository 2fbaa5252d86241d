"""Draw the planning lab's occupancy map, assets/maps/denir_map.png, from the rectangles below.

324 x 324 px at 16 px/m, world x and y from -10.1 to 10.15 m (the lab's "20.2 m x 20.2 m" rounds 20.25 m). Black (0) is occupied,
white (255) free; PNG row 0 is the top edge (y = +10.1 m). Run: `.venv/bin/python scripts/make_map.py`.
"""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np

SIZE_PX = 324
RES_M = 0.0625  # 16 px/m, from the lab sheet
ORIGIN_M = -10.1  # world coordinate of the map's lower-left corner, from the lab sheet
WALL_M = 0.5

# (name, x_min, x_max, y_min, y_max) in metres. Each is placed so that both of the lab's hand-waypoint
# paths keep at least 0.5 m (the robot's radius) of clearance; see assets/maps/README.md.
RECTANGLES = [
    # The borders run to the image's edges (the last row and column reach 10.15 m).
    ("border south", -10.2, 10.2, -10.2, -10.1 + WALL_M),
    ("border north", -10.2, 10.2, 10.1 - WALL_M, 10.2),
    ("border west", -10.2, -10.1 + WALL_M, -10.2, 10.2),
    ("border east", 10.1 - WALL_M, 10.2, -10.2, 10.2),
    # The concave trap: a cup open to the south-west, across the straight line from start to goal.
    ("trap north wall", 3.6, 6.6, 5.0, 5.5),
    ("trap east wall", 6.1, 6.6, 0.5, 5.5),
    ("trap south-east stub", 5.0, 6.6, 0.5, 1.0),
    # A wall south of the trap that turns the start's region eastwards.
    ("divider", -3.25, 1.8, -2.2, -1.7),
    # The narrow passage: a west wall with a 1.3 m gap (0.3 m of free C-space for a 1.0 m robot).
    ("west wall south", -3.25, -2.75, -9.6, 4.0),
    ("west wall north", -3.25, -2.75, 5.3, 9.6),
    # On the right edge, and close to the goal (8, 8).
    ("right-edge block", 8.9, 9.6, -3.5, 2.5),
    ("goal block north", 6.6, 7.2, 8.9, 9.6),
    ("goal block east", 8.8, 9.6, 6.2, 7.4),
    # Clutter in the west room and the south-east, so planners have choices to make.
    ("west room block", -8.0, -6.0, -1.0, 1.5),
    ("west room pillar", -6.0, -5.2, 6.0, 7.5),
    ("south-east block", 4.5, 7.0, -7.5, -5.5),
]


def draw() -> np.ndarray:
    """The map as a (324, 324) uint8 image, row 0 at the top."""
    occupied = np.zeros((SIZE_PX, SIZE_PX), dtype=bool)  # [iy, ix], iy increasing with y
    centres = ORIGIN_M + (np.arange(SIZE_PX) + 0.5) * RES_M
    for _, x0, x1, y0, y1 in RECTANGLES:
        xs = (centres >= x0) & (centres <= x1)
        ys = (centres >= y0) & (centres <= y1)
        occupied |= ys[:, None] & xs[None, :]
    return np.where(occupied[::-1], 0, 255).astype(np.uint8)


def main() -> None:
    path = Path(__file__).resolve().parent.parent / "assets" / "maps" / "denir_map.png"
    iio.imwrite(path, draw())
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
