"""benchmark/summarize.py on synthetic run folders with known means."""

import json
import os
import subprocess
import sys

from conftest import ROOT


def fake_run(root, name, env, algo, seed, final_return, curve, extra=None):
    d = os.path.join(root, name)
    os.makedirs(d)
    final = {"env_id": env, "exp_name": algo, "seed": seed, "global_step": curve[-1][0],
             "return_mean": final_return, "return_std": 1.0, "success_rate": 0.0, "episodes": 10,
             "sps": 100, "wall_s": 600.0, **(extra or {})}
    json.dump(final, open(os.path.join(d, "final.json"), "w"))
    with open(os.path.join(d, "eval.csv"), "w") as f:
        f.write("global_step,return_mean,return_std,success_rate,episodes,wall_s\n")
        f.writelines(f"{s},{r},1.0,0.0,10,1.0\n" for s, r in curve)


def test_table_and_plot_from_synthetic_runs(tmp_path):
    runs = tmp_path / "runs"
    for seed, final in ((1, 1000.0), (2, 2000.0), (3, 3000.0)):
        fake_run(runs, f"Hop__algo_a__{seed}", "Hop", "algo_a", seed, final, [(500, final / 2), (1000, final)])
    fake_run(runs, "Hop__bc__1", "Hop", "bc", 1, 1500.0, [(100, 1400.0), (200, 1500.0)], {"gradient_steps": 200})
    study = "test_synthetic_study"
    out = os.path.join(ROOT, "benchmark", "results", study)
    try:
        proc = subprocess.run([sys.executable, os.path.join(ROOT, "benchmark", "summarize.py"), "--study", study,
                               "--runs", str(runs / "*")], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        table = open(os.path.join(out, "table.md")).read()
        assert "| Hop | algo_a | 3 | 1,000 | 2000.0 ± 816.5 | 1000, 2000, 3000 | 10 |" in table
        assert "| Hop | bc | 1 | 0 (200 gradient steps) | 1500.0 ± 0.0 |" in table
        assert os.path.getsize(os.path.join(out, "curves.png")) > 10_000
    finally:
        subprocess.run(["rm", "-rf", out])
