"""The first run says that it compiles (issue 20 item 11, issue 24 item 5)."""

from __future__ import annotations

from auger_uq.model import batch


def test_a_cold_cache_is_announced_once(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(batch, "_cache_dir", lambda: tmp_path)
    monkeypatch.setattr(batch, "_CACHE_CHECKED", [False])
    batch._refresh_stale_cache()
    err = capsys.readouterr().err
    assert "compiling the batch solver" in err and str(tmp_path) in err
    batch._refresh_stale_cache()  # once per process
    assert capsys.readouterr().err == ""


def test_a_warm_cache_is_silent(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(batch, "_cache_dir", lambda: tmp_path)
    monkeypatch.setattr(batch, "_CACHE_CHECKED", [False])
    batch._refresh_stale_cache()  # writes the stamp
    capsys.readouterr()
    (tmp_path / "batch._solve_many-1.py311.nbi").write_bytes(b"")
    monkeypatch.setattr(batch, "_CACHE_CHECKED", [False])
    batch._refresh_stale_cache()
    assert capsys.readouterr().err == ""
