"""The README's promises: its Python example runs, its commands name real things."""

import re
from pathlib import Path

README = (Path(__file__).resolve().parent.parent / "README.md").read_text()


def test_python_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert blocks
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})


def test_first_two_commands_are_setup_and_tests():
    commands = re.findall(r"```bash\n(.*?)```", README, flags=re.S)[:2]
    assert commands[0].strip() == "bash setup.sh && .venv/bin/drake-mm simulate paper_5dof"
    assert commands[1].strip() == ".venv/bin/python -m pytest -q"
    ci = (Path(__file__).resolve().parent.parent / ".ci" / "run").read_text()
    assert "bash setup.sh" in ci and ".venv/bin/python -m pytest -q" in ci
