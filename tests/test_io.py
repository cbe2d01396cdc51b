"""Result files: outputs appear together or not at all; a crash keeps the old file."""

import json

import numpy as np
import pytest

from butterfly_mj.io import Report, write_json


def _figure():
    import matplotlib.figure

    fig = matplotlib.figure.Figure(figsize=(2, 2))
    fig.add_subplot().plot([0, 1], [1, 0])
    return fig


def _log(outputs, stem):
    outputs.npz(stem.with_suffix(".npz"), t=np.arange(3.0))


def test_publish_writes_the_summary_figures_and_log(tmp_path, capsys):
    report = Report("demo", {"x": 1.5}, figures={"a.png": _figure}, log=_log)
    written = report.publish(
        json_path=tmp_path / "s.json", plot_dir=tmp_path, log_stem=tmp_path / "run"
    )
    assert sorted(p.name for p in written) == ["a.png", "run.npz", "s.json"]
    data = json.loads((tmp_path / "s.json").read_text())
    assert data.pop("versions").keys() == {"mujoco", "butterfly_mj"}  # every JSON says them
    assert data == {"x": 1.5}
    assert np.load(tmp_path / "run.npz")["t"].tolist() == [0.0, 1.0, 2.0]
    assert "wrote" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "run.npz", "s.json"]


def test_a_failing_figure_publishes_nothing_and_keeps_the_old_summary(tmp_path):
    write_json(tmp_path / "s.json", {"old": True})

    def broken():
        raise RuntimeError("drawing failed")

    report = Report("demo", {"x": 2.0}, figures={"a.png": _figure, "b.png": broken}, log=_log)
    with pytest.raises(RuntimeError, match="drawing failed"):
        report.publish(json_path=tmp_path / "s.json", plot_dir=tmp_path, log_stem=tmp_path / "r")
    assert json.loads((tmp_path / "s.json").read_text()) == {"old": True}
    assert [p.name for p in tmp_path.iterdir()] == ["s.json"]  # no temporary file left either


def test_without_paths_nothing_is_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert Report("demo", {"x": 1.0}, figures={"a.png": _figure}).publish(quiet=True) == []
    assert list(tmp_path.iterdir()) == []


def test_a_signal_inside_an_import_is_raised_once_the_import_is_done():
    """A KeyboardInterrupt raised inside importlib's callbacks would be printed and lost: the
    handler defers it (SIGALRM, 10 ms) when the interrupted frame is in the import machinery."""
    import signal
    import time
    import types

    from butterfly_mj.io import interrupt_on_signals, received_signal, record_signal

    code = compile("pass", "<frozen importlib._bootstrap>", "exec")
    in_import = types.SimpleNamespace(f_code=code, f_back=None)
    try:
        with interrupt_on_signals():
            handler = signal.getsignal(signal.SIGTERM)
            handler(signal.SIGTERM, in_import)  # not raised here, inside the "import"
            assert received_signal() == signal.SIGTERM
            with pytest.raises(KeyboardInterrupt):
                time.sleep(1.0)  # raised by the deferred alarm, well before the second
    finally:
        record_signal(None)  # a recorded signal makes every later commit in this process refuse
    assert signal.getsignal(signal.SIGALRM) in (signal.SIG_DFL, None, signal.default_int_handler)
