"""Labelled frames and key-frame strips: what a filmed episode shows."""

import numpy as np
import pytest
from PIL import Image

from synergy_suite import video

_GREEN, _RED = (30, 140, 60), (170, 40, 40)


def _frames(count, value=128):
    return [np.full((120, 160, 3), value, np.uint8) for _ in range(count)]


def test_the_banner_shows_the_outcome_in_its_colour_and_the_rest_is_kept():
    won = video.annotate(_frames(3), 0, 2, "success", [0, 5, 30], 26)
    lost = video.annotate(_frames(3), 1, 2, "no_lift", [0, 0, 0], 26)
    assert tuple(won[0][1, -1]) == _GREEN and tuple(lost[0][1, -1]) == _RED
    assert all((f[-10:] == 128).all() for f in won + lost)  # below the banner: the frame
    assert not np.array_equal(won[0], won[2])  # the step and target count change
    with pytest.raises(ValueError, match="3 frames but 2 goal-step counts"):
        video.annotate(_frames(3), 0, 1, "success", [0, 1], 26)
    with pytest.raises(ValueError, match="3 frames but 3 goal-step counts and 2 steps"):
        video.annotate(_frames(3), 0, 1, "success", [0, 1, 2], 26, steps=[0, 4])
    # The banner names each frame's own step: frames 4 steps apart differ from
    # frames 1 step apart where nothing else changes.
    spaced = video.annotate(_frames(2), 0, 1, "success", [0, 0], 26, steps=[0, 4])
    dense = video.annotate(_frames(2), 0, 1, "success", [0, 0], 26)
    assert np.array_equal(spaced[0], dense[0]) and not np.array_equal(spaced[1], dense[1])


def test_the_strip_has_a_row_per_episode_of_evenly_spaced_frames(tmp_path):
    episodes = [[np.full((120, 160, 3), t, np.uint8) for t in range(10)],
                [np.full((120, 160, 3), 200, np.uint8)] * 4]
    path = tmp_path / "clip.png"
    video.write_strip(str(path), episodes, columns=3, width=80)
    strip = np.asarray(Image.open(path))
    assert strip.shape == (2 * 60, 3 * 80, 3)
    assert [int(strip[30, 40 + 80 * k, 0]) for k in range(3)] == [0, 4, 9]  # first, middle, last
    assert (strip[60:] == 200).all()
    assert video.strip_path("/x/clip.mp4") == "/x/clip.png"
    with pytest.raises(ValueError, match="at least one frame"):
        video.write_strip(str(tmp_path / "none.png"), [[]])
    assert not (tmp_path / "none.png").exists()
