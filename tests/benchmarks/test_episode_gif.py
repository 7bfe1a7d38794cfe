"""``python -m benchmarks.episode_gif``: the README's animation of a supervised episode."""

import numpy as np
from PIL import Image

from benchmarks import episode_gif
from multigoal_env import rendering


def test_the_gif_shows_a_whole_supervised_episode_with_the_safe_controller_acting(tmp_path, capsys):
    out = tmp_path / "episode.gif"
    episode_gif.main(["--out", str(out), "--every", "10", "--size", "120"])
    assert "frames" in capsys.readouterr().out
    with Image.open(out) as gif:
        assert gif.n_frames > 3 and gif.size == (120, 120)
    frames = episode_gif.supervised_frames(every=10, size=120)
    safe = np.array(rendering._ROBOT_SAFE, dtype=np.uint8)
    assert any(np.any(np.all(frame == safe, axis=-1)) for frame in frames)  # mode 2 was drawn
