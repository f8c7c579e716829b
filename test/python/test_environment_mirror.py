"""apply_environment: a Cell ends up holding exactly the published objects, and its checks see them."""
import numpy as np

from multi_arm_planner import Cell
from multi_arm_planner.environment_mirror import apply_environment


def _objects(cell):
    return [(o["name"], o["type"], o["dimensions"], o["pose"]) for o in cell.objects()]


def _at(x, y, z):
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def test_add_move_replace_remove():
    cell = Cell.load()
    base = _objects(cell)
    # A post where the upright left arm stands: its home becomes invalid.
    post = ("post", "cylinder", [0.05, 2.0], _at(-0.25, 0.1, 1.0))
    assert apply_environment(cell, base + [post]) == ["post"]
    assert not cell.check(cell.home)
    # Moved away: valid again, and only the post changed.
    assert apply_environment(cell, base + [post[:3] + (_at(0.0, 1.5, 1.0),)]) == ["post"]
    assert cell.check(cell.home)
    # Same name, other shape: replaced.
    apply_environment(cell, base + [("post", "sphere", [0.2], _at(0.25, 0.0, 0.9))])
    assert [o["type"] for o in cell.objects() if o["name"] == "post"] == ["sphere"]
    assert not cell.check(cell.home)
    # Unchanged input changes nothing; removal restores the configuration's environment.
    assert apply_environment(cell, _objects(cell)) == []
    assert apply_environment(cell, base) == ["post"]
    assert sorted(o["name"] for o in cell.objects()) == sorted(o[0] for o in base)
    assert cell.check(cell.home)
