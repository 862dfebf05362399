"""The concepts page's "BER with your own off-policy learner" example runs as printed and its
"How BER works" shows the reference back-step as the code has it, the README is a door, and
the package exports what it imports."""

import inspect
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CONCEPTS = ROOT / "docs" / "concepts.md"


def test_the_ber_example_trains_its_own_loss_on_minibatches_from_both_replays():
    text = CONCEPTS.read_text()
    section = text[text.index("## Using BER with your own off-policy learner") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert "range(1, 1001)" in code
    namespace: dict = {}
    exec(code.replace("range(1, 1001)", "range(1, 4)"), namespace)  # three epochs suffice
    replay, batch = namespace["replay"], namespace["batch"]
    assert len(replay.forward_replay) and len(replay.backward_replay)
    assert batch.shape == (128,) and replay.backward_key in batch.keys(True)
    assert namespace["optimiser"].state  # the loss took its steps on those minibatches


def test_the_package_exports_load_on_first_use_without_torch_at_import():
    probe = (
        "import sys, ber_torchrl\n"
        "before = 'torch' in sys.modules\n"
        "names = [getattr(ber_torchrl, n).__name__ for n in ber_torchrl.__all__]\n"
        "print(before, names == ber_torchrl.__all__)\n"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert result.stdout.split() == ["False", "True"], result.stderr[-1000:]


def test_the_readme_is_at_most_150_lines():
    assert len(README.read_text().splitlines()) <= 150


def test_how_ber_works_shows_the_reference_back_step_as_the_code_has_it():
    from ber_torchrl.transforms.back_step import reference_back_step

    text = CONCEPTS.read_text()
    section = text[text.index("## How BER works") : text.index("## Using BER with your own")]
    shown = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert shown == inspect.getsource(reference_back_step)
