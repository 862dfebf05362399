"""Small numpy drawings for the gymnasium envs' ``render()``, and the window of "human" mode.

Frames are drawn with numpy alone, so that ``render_mode="rgb_array"`` adds no dependency and
works headless (video recorders, CI). matplotlib (already installed for the plots) is imported
only to show frames in a window, and only where there is a display to show them on.
"""

from __future__ import annotations

import os
import sys

import numpy as np

Colour = tuple[int, int, int]
WHITE: Colour = (255, 255, 255)
#: matplotlib's built-in backends that draw to files only: a window would never appear.
NON_INTERACTIVE_BACKENDS = frozenset({"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"})


def canvas(height: int, width: int, colour: Colour = WHITE) -> np.ndarray:
    """A ``uint8`` RGB image ``[height, width, 3]`` filled with ``colour``."""
    image = np.empty((height, width, 3), np.uint8)
    image[...] = colour
    return image


def draw_points(image: np.ndarray, points: np.ndarray, colour: Colour, radius: int = 0) -> None:
    """Stamp a square of side 2 ``radius`` + 1 at each (row, col) of ``points`` ``[..., 2]``.

    Points off the image or not finite are skipped, so that a body leaving the frame is cut
    at its edge instead of raising.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    pixels = np.rint(points[np.isfinite(points).all(-1)]).astype(np.int64)
    height, width = image.shape[:2]
    for d_row in range(-radius, radius + 1):
        for d_col in range(-radius, radius + 1):
            rows, cols = pixels[:, 0] + d_row, pixels[:, 1] + d_col
            inside = (rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)
            image[rows[inside], cols[inside]] = colour


def draw_polyline(image: np.ndarray, points: np.ndarray, colour: Colour, radius: int = 0) -> None:
    """The segments joining consecutive (row, col) ``points`` ``[N, 2]``, without gaps.

    Each segment is sampled at most half a pixel apart; one longer than the image's height
    plus width (never so for the envs' bodies) is sampled at that many points, dotted,
    so that a far-off point cannot exhaust memory.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    cap = 2 * sum(image.shape[:2])
    samples = [points[-1:]]
    for start, end in zip(points[:-1], points[1:], strict=True):
        length = float(np.hypot(*(end - start)))
        n = min(int(np.ceil(2 * length)), cap) + 1 if np.isfinite(length) else 1
        fractions = np.linspace(0.0, 1.0, n, endpoint=False)[:, None]
        samples.append(start + fractions * (end - start))
    draw_points(image, np.concatenate(samples), colour, radius)


def draw_disc(image: np.ndarray, centre: np.ndarray, radius: float, colour: Colour) -> None:
    """A filled disc of ``radius`` pixels around the (row, col) ``centre``."""
    rows, cols = np.ogrid[: image.shape[0], : image.shape[1]]
    row, col = np.asarray(centre, dtype=np.float64)
    image[(rows - row) ** 2 + (cols - col) ** 2 <= radius**2] = colour


def world_to_pixels(xy: np.ndarray, centre: np.ndarray, half_width: float, size: int) -> np.ndarray:
    """(row, col) ``[..., 2]`` of world points (x, y) ``[..., 2]`` in a square ``size`` image
    showing ``half_width`` around ``centre`` each way, x to the right and y up."""
    scale = (size - 1) / (2 * half_width)
    middle = (size - 1) / 2
    offset = (np.asarray(xy, dtype=np.float64) - np.asarray(centre, dtype=np.float64)) * scale
    return np.stack([middle - offset[..., 1], middle + offset[..., 0]], axis=-1)


def has_display() -> bool:
    """Whether a window can open: where X11 or Wayland serve windows (Linux, the BSDs), only
    when ``DISPLAY`` or ``WAYLAND_DISPLAY`` is set; macOS and Windows always have one."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _matplotlib_backend() -> str:
    import matplotlib

    return matplotlib.get_backend().lower()  # resolves the automatic choice (Agg if no GUI)


def why_no_window() -> str | None:
    """Why a ``render_mode="human"`` window could not appear here (no display, or a
    matplotlib backend that draws to files only), in words; None where it can."""
    if not has_display():
        return "no display was found: DISPLAY and WAYLAND_DISPLAY are unset"
    backend = _matplotlib_backend()
    if backend in NON_INTERACTIVE_BACKENDS:
        return f"the matplotlib backend {backend!r} draws to files only (see MPLBACKEND)"
    return None


class Window:
    """A matplotlib figure showing the latest frame, each held ``1 / fps`` seconds (the env's
    real time). Closed by the user, it opens again at the next frame."""

    def __init__(self, title: str, fps: float) -> None:
        self.title, self.fps = title, fps
        self._figure = None
        self._artist = None

    def show(self, image: np.ndarray) -> None:
        """Show ``image`` (RGB ``uint8``) and run the GUI loop for one frame's time."""
        import matplotlib.pyplot as plt

        if self._figure is None or not plt.fignum_exists(self._figure.number):
            self._figure, axes = plt.subplots(num=self.title)
            axes.set_axis_off()
            self._artist = axes.imshow(image)
        else:
            self._artist.set_data(image)
            plt.figure(self._figure.number)  # make it the one that plt.pause draws
        plt.pause(1 / self.fps)

    def close(self) -> None:
        """Close the figure (again, harmlessly)."""
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = self._artist = None
