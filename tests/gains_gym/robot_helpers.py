"""Helpers shared by the external-problem tests: a space file and the fake robot."""

import json
import sys
from pathlib import Path

ROBOT = Path(__file__).with_name("fake_robot.py")

SPACE = """name = "toy"
[[gain]]
name = "kp"
unit = "1/s^2"
lower = 10.0
upper = 50.0
levels = 5
start = 20.0
hard_lower = 5.0
hard_upper = 60.0
max_change = 15.0

[[gain]]
name = "kd"
unit = "1/s"
lower = 1.0
upper = 9.0
levels = 5
start = 5.0
"""


def space_file(tmp_path: Path, text: str = SPACE) -> Path:
    path = tmp_path / "toy.toml"
    path.write_text(text)
    return path


def command() -> str:
    return f"{sys.executable} {ROBOT}"


def log_lines(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
