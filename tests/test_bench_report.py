"""The benchmark page generator (python/depthray/bench_report.py): a report from a real, small
harness run on the bundled Spot, with a depthray method standing in for a peer, written to a
page, its results JSON and its plot, and written again from the JSON alone."""

from __future__ import annotations

import json
from dataclasses import asdict

import pytest

import depthray
from depthray import bench, bench_report


@pytest.fixture(scope="module")
def report():
    mesh = depthray.load_mesh(depthray.example_mesh_path())
    runners = [bench._ours("bvh", 1), bench._ours("raster", 1)]
    stand_in = bench._ours("naive", 1)  # slow on purpose: depthray must come out faster
    stand_in.name, stand_in.kind = "Peer", "peer"
    results = []
    for job in (("3 x 32² persp", "fibonacci:3", 32, "perspective"),
                ("2 x 64² persp", "fibonacci:2", 64, "perspective")):
        results += bench.run_job("spot", mesh, None, None, job, 1, runners + [stand_in], 1,
                                 lambda _: None)
    machine = {"cpu": "Test CPU", "cores": 2, "python": "3", "depthray": depthray.__version__,
               "date": "2026-01-01 00:00", **bench_report.machine_extras()}
    return {"machine": machine, "run": {"argv": ["--models", "spot"], "repeat": 1},
            "missing_peers": [], "results": [asdict(r) for r in results],
            "memory": [{"mesh": "spot", "runner": "bvh", "peak_mb": 10.0, "increment_mb": 1.0}]}


def test_page_has_one_table_per_job_with_ratios(report, tmp_path):
    page_path = tmp_path / "BENCHMARKS.md"
    written = bench_report.write_page(report, page_path)
    assert page_path in written and (tmp_path / "benches" / "results.json") in written
    text = page_path.read_text()
    assert "depthray bench --models spot --write-md BENCHMARKS.md" in text
    assert "### 3 x 32² persp" in text and "### 2 x 64² persp" in text
    header = next(ln for ln in text.splitlines() if ln.startswith("| mesh | threads | runner"))
    assert header.endswith("| ÷ Peer |")
    # Every depthray row has a "per view / total" ratio against the peer, below 1 (naive is slow).
    rows = [ln for ln in text.splitlines() if ln.startswith("| spot | 1 | `")]
    assert len(rows) == 4
    for ln in rows:
        per_view, total = (float(x) for x in ln.rstrip(" |").rsplit("| ", 1)[1].split(" / "))
        assert 0 < per_view < 1 and 0 < total, ln
    assert "| CPU | Test CPU |" in text
    # Tables are well formed: every row of a table as wide as its header.
    for block in text.split("\n\n"):
        table = [ln for ln in block.splitlines() if ln.startswith("|")]
        if table:
            assert len({ln.count("|") for ln in table}) == 1, block
    if (tmp_path / "benches" / "bench.png").exists():
        assert "(benches/bench.png)" in text


def test_page_is_written_again_from_the_json(report, tmp_path):
    first = tmp_path / "a" / "BENCHMARKS.md"
    bench_report.write_page(report, first)
    saved = tmp_path / "a" / "benches" / "results.json"
    assert json.loads(saved.read_text()) == report
    second = tmp_path / "b" / "BENCHMARKS.md"
    second.parent.mkdir()
    assert bench.main(["--from-json", str(saved), "--write-md", str(second)]) == 0
    assert second.read_text() == first.read_text()


def test_page_shows_the_retrieval_results_when_present(report, tmp_path):
    page_path = tmp_path / "BENCHMARKS.md"
    bench_report.write_page(report, page_path)
    assert "## Shape retrieval" not in page_path.read_text()
    metrics = ["NN", "FT", "ST", "E", "DCG", "mAP"]
    doc = {"command": "python benches/retrieval.py", "date": "2026-01-01", "dataset": "subset",
           "models": 100, "size": 64, "views": 20, "jobs": 2, "metrics": metrics,
           "rows": [{"pipeline": "dbd", **{m: 0.5 for m in metrics}, "wall_s": 4.0, "cpu_s": 2.0},
                    {"pipeline": "bof", **{m: 0.75 for m in metrics}, "wall_s": 10.0,
                     "cpu_s": 5.0}]}
    (tmp_path / "benches" / "retrieval.json").write_text(json.dumps(doc))
    bench_report.write_page(report, page_path)
    text = page_path.read_text()
    assert "## Shape retrieval" in text and "100 models of subset" in text
    row = next(ln for ln in text.splitlines() if ln.startswith("| `bof` |"))
    assert row == "| `bof` | 0.750 | 0.750 | 0.750 | 0.750 | 0.750 | 0.750 | 10.0 | 5.0 | 2.5 |"


def test_page_shows_the_other_benchmarks_sections_when_present(report, tmp_path):
    """cast_rays, surface outputs: each section appears when its JSON is beside the page and
    shows the measured numbers and ratios."""
    from depthray.bench_report import write_page

    (tmp_path / "benches").mkdir(exist_ok=True)
    outputs = {"command": "python benches/outputs.py", "date": "2026-01-01 00:00", "cores": 2,
               "python": "3.11", "load_avg_start": [0.1, 0.2, 0.3], "load_avg_end": [0.4, 0.5, 0.6],
               "rounds": 7,
               "results": {"spot": {"triangles": 5856, "method": "raster", "size": 512,
                                    "ms": {"depth": 2.0, "normal+points": 5.0, "all": 6.0},
                                    "ratio": {"depth": 1.0, "normal+points": 2.5, "all": 3.0}}}}
    rays = {"command": "python benches/cast_rays.py", "date": "2026-01-01", "cores": 2,
            "load_avg_start": [1, 1, 1], "load_avg_end": [1, 1, 1],
            "results": [{"mesh": "bunny", "threads": 1, "rays": 1000000, "size": 512,
                         "incoherent_s": {"depthray": 0.5, "open3d": 0.25},
                         "camera_s": {"depthray": 0.1, "packet": 0.05, "open3d": 0.2}}]}
    (tmp_path / "benches" / "outputs.json").write_text(json.dumps(outputs))
    (tmp_path / "benches" / "cast_rays.json").write_text(json.dumps(rays))
    write_page(report, tmp_path / "BENCHMARKS.md")
    text = (tmp_path / "BENCHMARKS.md").read_text()
    assert "## Surface outputs" in text and "## cast_rays" in text
    assert "| spot | 5,856 | `raster` | 2.00 | 5.00 | 2.50 | 6.00 | 3.00 |" in text
    assert "| bunny | 1 | 2.00 | 4.00 | 0.50 |" in text
