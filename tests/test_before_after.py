"""experiments/before_after.py: the commit before is the tree BEFORE_PATH makes `import binpick` find, this tree
the installed one, in turn each round."""

import os

from binpick.experiments import before_after

CODE = ("import json, binpick.experiments.before_after as m; print('noise'); "
        "print(json.dumps({'where': m.__file__}))")


def test_rounds_alternate_the_commit_before_and_this_tree(tmp_path, monkeypatch, capsys):
    here = os.path.dirname(os.path.dirname(os.path.realpath(before_after.__file__)))  # the repository: binpick
    (tmp_path / "binpick").symlink_to(here)
    monkeypatch.setattr(before_after, "BEFORE_PATH", str(tmp_path))
    runs = before_after.alternate(CODE, 2)
    assert list(runs) == ["before1", "after1", "before2", "after2"]
    assert all(runs[k]["where"].startswith(str(tmp_path)) for k in ("before1", "before2"))
    assert not any(runs[k]["where"].startswith(str(tmp_path)) for k in ("after1", "after2"))
    assert capsys.readouterr().out.splitlines()[0].startswith("before 1 {'where'")


def test_a_module_of_the_commit_before_loads_from_its_tree(tmp_path, monkeypatch):
    here = os.path.dirname(os.path.dirname(os.path.realpath(before_after.__file__)))
    (tmp_path / "binpick").symlink_to(here)
    monkeypatch.setattr(before_after, "BEFORE_PATH", str(tmp_path))
    module = before_after.before_module("sim/errors.py")
    assert module.__file__ == str(tmp_path / "binpick" / "sim" / "errors.py") and hasattr(module, "ConfigError")
    assert before_after.environment(True)["PYTHONPATH"] == str(tmp_path)
    assert before_after.environment(False).get("PYTHONPATH") == os.environ.get("PYTHONPATH")
    assert before_after.environment(False)["MUJOCO_GL"] == "egl"
