"""Space files: a good file loads; bad ones fail on load with the line and the field."""

import pytest

from gains_core.errors import InvalidConfiguration
from gains_core.space_file import load_space_file, parse_space_text

GOOD = """name = "my_robot"
[[gain]]
name = "kp_knee"
unit = "N m/rad"
lower = 100.0
upper = 1500.0
step = 200.0
start = 500.0
hard_lower = 50.0
hard_upper = 2000.0
max_change = 300.0

[[gain]]
name = "kd_knee"
lower = 1.0
upper = 9.0
levels = 5
"""


def test_good_file(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text(GOOD)
    sf = load_space_file(path)
    assert sf.space.name == "my_robot" and sf.space.names == ("kp_knee", "kd_knee")
    assert sf.space.levels.tolist() == [8, 5] and sf.space.gains[0].unit == "N m/rad"
    assert sf.start == [500.0, 5.0]  # the middle grid value by default
    assert sf.limits[0].hard_lower == 50.0 and sf.limits[1].hard_upper == 9.0
    assert sf.limits[0].max_change == 300.0 and sf.limits[1].max_change == float("inf")
    assert sf.text == GOOD


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("[[gain]]\nname = 'k'\nupper = 1.0\nlevels = 3\n", 1, "'lower' is missing"),
        ("[[gain]]\nname = 'k'\nlower = 2.0\nupper = 1.0\nlevels = 3\n", 4, "'upper'"),
        ("[[gain]]\nname = 'k'\nlower = 0.0\nupper = 1.0\nlevls = 3\n", 5, "unknown key 'levls'"),
        ("[[gain]\nname = 'k'\n", 1, "syntax error"),
        ("[[gain]]\nname = 'k'\nlower = 0.0\nupper = 1.0\nstep = 0.3\n", 5, "'step'"),
        ("[[gain]]\nname = 'k'\nlower = 0.0\nupper = 1.0\nlevels = 3\nstart = 2.0\n", 6, "'start'"),
        (
            GOOD + "[[gain]]\nname = 'x'\nlower = 0.0\nupper = 1.0\nlevels = 3\nhard_lower = 0.5\n",
            23,
            "hard_lower",
        ),
        (
            "nam = 'x'\n[[gain]]\nname = 'k'\nlower = 0.0\nupper = 1.0\nlevels = 3\n",
            1,
            "unknown key 'nam'",
        ),
    ],
)
def test_bad_files_name_the_line(text, line, words):
    with pytest.raises(InvalidConfiguration) as info:
        parse_space_text(text, "bad.toml")
    message = str(info.value)
    assert message.startswith(f"bad.toml, line {line}:"), message
    assert words in message
