"""The README's "BER with your own off-policy learner" example runs as printed."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_ber_example_runs_and_samples_from_both_replays():
    text = README.read_text()
    section = text[text.index("## Using BER with your own off-policy learner") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert "range(1, 1001)" in code
    namespace: dict = {}
    exec(code.replace("range(1, 1001)", "range(1, 4)"), namespace)  # three epochs suffice
    replay, batch = namespace["replay"], namespace["batch"]
    assert len(replay.forward_replay) and len(replay.backward_replay)
    assert batch.shape == (128,) and replay.backward_key in batch.keys(True)
