"""`huggiebot train`, `train --base --add` and `evaluate` as a user runs them, on small corpora."""

from __future__ import annotations

import hashlib
import json
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from services.perception.classify import load_classifier
from sim.touch.corpus import write_corpus

pytestmark = pytest.mark.service
CLI = [sys.executable, "-m", "common.cli"]


def corpus_sha256(root: Path) -> str:
    """The corpus's hash as its format defines it: the manifest, then each hug's samples and
    annotations, in the manifest's order."""
    manifest = root / "manifest.json"
    digest = hashlib.sha256(manifest.read_bytes())
    for hug in json.loads(manifest.read_text())["hugs"]:
        digest.update((root / hug["samples"]).read_bytes())
        marks = root / hug["annotations"]
        if marks.exists():
            digest.update(marks.read_bytes())
    return digest.hexdigest()


def huggiebot(*args: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*CLI, *args], capture_output=True, text=True, timeout=timeout, check=False
    )


@pytest.fixture(scope="module")
def corpora(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("corpora")
    base = write_corpus(root / "base", users=6, hugs=8, seed=3)
    new = write_corpus(root / "new", users=2, hugs=4, seed=4)
    return base, new


def test_train_writes_the_report_and_a_loadable_model(
    corpora: tuple[Path, Path], tmp_path: Path
) -> None:
    base, _ = corpora
    model = tmp_path / "m.onnx"
    out = huggiebot(
        "train",
        str(base),
        "--quick",
        "--trees",
        "15",
        "--grid-trees",
        "15",
        "--out",
        str(tmp_path / "run"),
        "--model",
        str(model),
    )
    assert out.returncode == 0, out.stderr
    report = json.loads((tmp_path / "run" / "report.json").read_text())
    assert report["classes"] == ["hold", "pat", "rub", "squeeze"]
    protocols = {p["name"]: p for p in report["protocols"]}
    assert set(protocols) == {"paper", "users"}
    folds = protocols["users"]["folds"]
    tested = [u for f in folds for u in f["test_users"]]
    assert len(folds) == 6 and sorted(tested) == [f"P{i:02d}" for i in range(1, 7)]
    assert set(protocols["users"]["per_user"]) == set(tested)  # every user tested once
    over = protocols["users"]["over_folds"]["balanced_accuracy"]
    assert over["lo"] <= over["mean"] <= over["hi"] and over["n"] == 6
    for protocol in protocols.values():
        scores, hold = protocol["scores"], protocol["always_hold"]
        assert hold["balanced_accuracy"] == pytest.approx(0.25)
        assert scores["balanced_accuracy"] >= 0.6 and scores["macro_f1"] >= 0.6, scores
        confusion = np.array(protocol["confusion"])
        assert confusion.shape == (4, 4) and confusion.sum() == protocol["test_segments"]
        accuracy = np.trace(confusion) / confusion.sum()
        assert protocol["test_accuracy"] == pytest.approx(accuracy)
        always_hold = confusion[0].sum() / confusion.sum()  # what "hold" for all would score
        recall = np.diag(confusion) / confusion.sum(axis=1)
        assert accuracy >= always_hold + 0.1, (protocol["name"], accuracy, always_hold)
        assert recall.mean() >= 0.6 and recall.min() >= 0.5, (protocol["name"], recall)
    for name in ("report.md", "confusion_paper.png", "confusion_users.png", "per_user.png"):
        assert (tmp_path / "run" / name).stat().st_size > 0
    assert "grouped folds" in out.stdout and "balanced accuracy" in out.stdout
    meta = load_classifier(str(model)).model.meta
    assert (meta.window, meta.overlap, meta.threshold) == (50, 37, 0.75)
    assert meta.classes == ("hold", "pat", "rub", "squeeze")
    assert meta.training_data_sha256 == report["training_data_sha256"] == corpus_sha256(base)
    ev = huggiebot(
        "evaluate", str(base), "--model", str(model), "--step", "model", "--out", str(tmp_path)
    )
    assert ev.returncode == 0 and "trained on this very corpus" in ev.stderr, ev.stderr
    figures = json.loads((tmp_path / "evaluate.json").read_text())
    assert figures["step"] == 50 - 37 and len(figures["warnings"]) >= 1


def test_transfer_and_evaluate(corpora: tuple[Path, Path], tmp_path: Path) -> None:
    base, new = corpora
    model = tmp_path / "t.onnx"
    out = huggiebot(
        "train",
        "--base",
        str(base),
        "--add",
        str(new),
        "--base-users",
        "3",
        "--trees",
        "15",
        "--out",
        str(tmp_path / "tr"),
        "--model",
        str(model),
    )
    assert out.returncode == 0, out.stderr
    summary = json.loads((tmp_path / "tr" / "transfer.json").read_text())
    # 80 % of 3 users' 8 hugs (round(6.4) = 6 each) plus all 8 new-torso hugs
    assert summary["train_recordings"] == 3 * 6 + 8
    assert summary["held_out"] == 3 * 2
    # held-out segments are about two thirds holds: an always-hold model scores near 0.67
    assert summary["held_out_accuracy"] >= 0.8, summary
    ev = huggiebot("evaluate", str(new), "--model", str(model), "--out", str(tmp_path / "ev"))
    assert ev.returncode == 0, ev.stderr
    figures = json.loads((tmp_path / "ev" / "evaluate.json").read_text())
    assert set(figures["per_user"]) == {"P01", "P02"}
    assert all(h["detections"] > 0 for h in figures["hugs"]) and len(figures["hugs"]) == 8
    assert figures["mean_user_accuracy"] >= 0.8
    assert figures["always_hold_mean_user_accuracy"] == 1.0  # why lenient alone says little
    strict = figures["strict"]
    assert strict["always_hold"]["balanced_accuracy"] == pytest.approx(0.25)
    assert strict["overall"]["balanced_accuracy"] >= 0.6, strict["overall"]
    assert strict["overall"]["windows"] > 0 and figures["step"] > 0
    assert (tmp_path / "ev" / "confusion.png").exists()
    # the transfer model was trained on these very new-torso hugs (another data hash, though)
    assert not any("this very corpus" in w for w in figures["warnings"]), figures["warnings"]
    # every gesture is seen, soon after it starts (a model that never names one has no delay)
    delays = figures["median_delay_s"]
    assert set(delays) == {"pat", "rub", "squeeze"} and all(0 < d < 2.0 for d in delays.values())
    assert all(figures["p90_delay_s"][g] >= delays[g] for g in delays)
    assert (tmp_path / "ev" / "per_user.png").exists()


def test_a_pickled_model_is_refused_by_every_command(
    tmp_path: Path, corpora: tuple[Path, Path]
) -> None:
    evil = tmp_path / "evil.onnx"
    evil.write_bytes(pickle.dumps(["not", "a", "model"]))
    ev = huggiebot("evaluate", str(corpora[1]), "--model", str(evil), "--out", str(tmp_path))
    assert ev.returncode == 2 and "pickle" in ev.stderr and "Traceback" not in ev.stderr
    per = huggiebot("perception", "--model", str(evil), "--bus-port", "1")
    assert per.returncode == 2 and "pickle" in per.stderr and "Traceback" not in per.stderr


def test_bad_inputs_are_named(tmp_path: Path) -> None:
    out = huggiebot("train", str(tmp_path / "nowhere"))
    assert out.returncode == 2 and "no manifest.json" in out.stderr
    out = huggiebot("train", "--base", str(tmp_path))
    assert out.returncode == 2 and "--base and --add go together" in out.stderr
