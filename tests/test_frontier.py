"""``redgraf frontier`` end to end on a tiny budget: every point and filter gets the stress verdict's figures."""

import json

import pytest

from redgraf_env.train import stress as stress_module
from redgraf_env.train.cli import main


def test_frontier_smoke(tmp_path, monkeypatch):
    monkeypatch.setitem(stress_module.BUDGETS, "quick", stress_module.Budget(episodes=2, steps=12, timesteps=512))
    for slow in ("cem", "line_search"):
        monkeypatch.setitem(stress_module.ATTACKS, slow, stress_module.ATTACKS["random"])
    out = tmp_path / "f"
    argv = ["frontier", "--kappa", "1.2,2", "--alpha-fraction", "0.1,1", "--algorithms", "cwtm,sdfd"]
    assert main([*argv, "--out", str(out), "--json", str(tmp_path / "f.json")]) == 0
    payload = json.loads((tmp_path / "f.json").read_text())
    assert [(p["kappa"], p["alpha_fraction"]) for p in payload["points"]] == [
        (1.2, 0.1),
        (1.2, 1.0),
        (2.0, 0.1),
        (2.0, 1.0),
    ]
    for point in payload["points"]:
        for alg in ("cwtm", "sdfd"):
            f = point["filters"][alg]
            assert f["strongest"] in f["attacks"] and f["floor"] == pytest.approx(f["attacks"]["none"])
            if f["R_star"] is not None:
                assert f["tightness"] * f["R_star"] == pytest.approx(f["achieved"])
    cwtm_small_step = payload["points"][0]["filters"]["cwtm"]
    assert cwtm_small_step["R_star"] is None and cwtm_small_step["tightness"] is None  # gamma = 2 at alpha = 0.1 / L~
    assert payload["points"][1]["filters"]["cwtm"]["R_star"] is not None  # kappa 1.2, alpha = 1 / L~: Type-II
    for name in ("frontier.md", "frontier.json", "frontier.png"):
        assert (out / name).stat().st_size > 100
    with pytest.raises(SystemExit, match="already holds a frontier run"):
        main([*argv, "--out", str(out)])
