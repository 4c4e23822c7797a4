import json
import subprocess
import sys

import pytest

from robhar.cli import main


@pytest.mark.slow
def test_data_stats_json(shared, capsys):
    root = shared / "data" / "mmactivity"
    if not root.is_dir():
        pytest.skip(f"{root} absent")
    assert main(["data", "stats", "--root", str(root), "--json", "--near-field", "0.2"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["per_split"]["Train"]["files"] == 131 and d["per_split"]["Test"]["files"] == 55
    assert d["removed_points"]["Train"] > 0


@pytest.mark.slow
def test_data_plot_writes_png(tmp_path):
    from tests.robhar.test_data import make_seq

    path = make_seq(n_points=[4] * 20).save(tmp_path / "s.npz")
    assert main(["data", "plot", str(path), "--out", str(tmp_path / "f.png")]) == 0
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_bad_file_is_one_line_error(tmp_path, capsys):
    assert main(["data", "plot", str(tmp_path / "missing.npz"), "--out", str(tmp_path / "x.png")]) == 2
    assert "missing.npz" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("cmd", [[], ["data"], ["data", "stats"], ["data", "plot"]])
def test_help_has_examples(cmd):
    out = subprocess.run([sys.executable, "-m", "robhar.cli", *cmd, "--help"], capture_output=True,
                         text=True, check=True).stdout
    assert "example" in out


@pytest.mark.slow  # imports torch (the models)
def test_train_model_choices_are_the_registry(monkeypatch, capsys):
    from robhar import models
    from robhar.cli import build_parser

    parser = build_parser()
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(["train", "--model", "nope"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'nope'" in err
    assert all(repr(name) in err for name in models.MODELS)
    # a model registered later is a choice: nothing else lists the names
    monkeypatch.setitem(models.MODELS, "my-model", models.LPNGRU)
    assert build_parser().parse_args(["train", "--model", "my-model"]).model == "my-model"
