"""The numpy drawings behind the gymnasium envs' frames, and the "human" window."""

import sys

import numpy as np
import pytest

from ber_torchrl.envs import render

RED = (255, 0, 0)


def _red(image):
    return (image == np.array(RED, np.uint8)).all(-1)


def test_canvas_is_uint8_rgb_of_the_given_size():
    image = render.canvas(3, 5, (1, 2, 3))
    assert image.dtype == np.uint8 and image.shape == (3, 5, 3)
    assert (image == [1, 2, 3]).all()


def test_polyline_is_drawn_without_gaps():
    image = render.canvas(40, 40)
    render.draw_polyline(image, np.array([[1.0, 1.0], [30.0, 12.0], [5.0, 38.0]]), RED)
    red = np.argwhere(_red(image))
    assert set(red[:, 0]) == set(range(1, 31)) and set(red[:, 1]) == set(range(1, 39))
    # 8-connected: every drawn pixel but the ends has a drawn neighbour on each side
    near = np.abs(red[:, None] - red[None]).max(-1) == 1
    assert (near.sum(1) >= 1).all()
    assert _red(image)[[1, 30, 5], [1, 12, 38]].all()  # the vertices themselves


def test_points_off_the_image_and_not_finite_are_skipped():
    image = render.canvas(10, 10)
    points = np.array([[-5.0, 2.0], [2.0, 50.0], [np.nan, 3.0], [np.inf, 1.0], [4.0, 4.0]])
    render.draw_points(image, points, RED, radius=1)
    assert np.argwhere(_red(image)).tolist() == [[r, c] for r in (3, 4, 5) for c in (3, 4, 5)]
    image = render.canvas(10, 10)
    render.draw_polyline(image, np.array([[5.0, 5.0], [5.0, 1e12]]), RED)  # 40 samples, not 2e12
    assert np.argwhere(_red(image)).tolist() == [[5, 5]]


def test_disc_covers_its_radius_only():
    image = render.canvas(21, 21)
    render.draw_disc(image, np.array([10.0, 10.0]), 5, RED)
    rows, cols = np.nonzero(_red(image))
    assert (np.hypot(rows - 10, cols - 10) <= 5).all() and len(rows) == 81


def test_world_to_pixels_puts_the_centre_in_the_middle_x_right_and_y_up():
    xy = np.array([[1.0, 2.0], [2.0, 2.0], [1.0, 3.0], [0.0, 1.0]])
    pixels = render.world_to_pixels(xy, np.array([1.0, 2.0]), half_width=1.0, size=101)
    np.testing.assert_allclose(pixels, [[50, 50], [50, 100], [0, 50], [100, 0]])


def test_has_display_checks_display_and_wayland_display(monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert not render.has_display()
    monkeypatch.setenv("WAYLAND_DISPLAY", "wayland-0")
    assert render.has_display()
    monkeypatch.delenv("WAYLAND_DISPLAY")
    monkeypatch.setenv("DISPLAY", ":0")
    assert render.has_display()
    monkeypatch.setattr(sys, "platform", "darwin")
    monkeypatch.delenv("DISPLAY")
    assert render.has_display()


def test_window_shows_updates_and_closes_its_figure():
    plt = pytest.importorskip("matplotlib.pyplot")
    window = render.Window("test window", fps=1000)
    first = render.canvas(4, 6, (0, 0, 0))
    window.show(first)
    figures = plt.get_fignums()
    window.show(render.canvas(4, 6, RED))
    assert plt.get_fignums() == figures  # the same figure, updated
    assert tuple(window._artist.get_array()[0, 0]) == RED
    window.close()
    window.close()  # harmless
    assert "test window" not in plt.get_figlabels()
