"""The outer ring written once (issue 19): one Registry, one suffix table per medium, one home for every error and
warning class, one recognizer spec type, the simulator declared as a capability."""

from __future__ import annotations

import ast
import warnings
from pathlib import Path

import pytest

import parc.errors as errors
from parc.errors import ConfigError, ParcWarning
from parc.registry import Registry

ROOT = Path(__file__).resolve().parents[1] / "src" / "parc"

#: exceptions that are control flow, not errors a user sees (a stop signal, a scan's internal "ran out")
NOT_ERRORS = {"Truncated"}  # salvage.py's private control-flow signal, never raised out of it


def _exception_classes() -> list[tuple[str, str]]:
    out = []
    for path in ROOT.rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                bases = [ast.unparse(b) for b in node.bases]
                if any(b.endswith(("Error", "Exception", "Warning", "Interrupt")) for b in bases):
                    out.append((path.relative_to(ROOT).as_posix(), node.name))
    return out


def test_every_error_and_warning_class_is_in_errors_py() -> None:
    elsewhere = sorted(f"{p}: {n}" for p, n in _exception_classes() if p != "errors.py" and n not in NOT_ERRORS)
    assert not elsewhere, "error and warning classes belong in parc/errors.py:\n" + "\n".join(elsewhere)


def test_every_warning_issued_has_a_parc_warning_class() -> None:
    # warnings.warn("text") would be a bare UserWarning, which ParcWarning filters do not reach
    bare = []
    for path in sorted(ROOT.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and ast.unparse(node.func) == "warnings.warn" and node.args:
                first = node.args[0]
                category = (
                    node.args[1]
                    if len(node.args) > 1
                    else next((k.value for k in node.keywords if k.arg == "category"), None)
                )
                if category is not None:
                    ok = ast.unparse(category).endswith("Warning")
                else:  # a warning instance: built here from a Warning class, or a variable holding one
                    ok = isinstance(first, ast.Name) or (
                        isinstance(first, ast.Call) and ast.unparse(first.func).endswith("Warning")
                    )
                if not ok:
                    bare.append(f"{path.relative_to(ROOT).as_posix()}:{node.lineno}")
    assert not bare, "warnings.warn without a ParcWarning class: " + ", ".join(bare)


def test_every_warning_derives_from_parc_warning() -> None:
    found = [getattr(errors, n) for _, n in _exception_classes() if n.endswith("Warning")]
    assert found and all(issubclass(w, ParcWarning) and issubclass(w, UserWarning) for w in found)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("ignore", ParcWarning)
        warnings.warn(errors.RecognitionWarning("x"), stacklevel=1)
    assert seen == []


def test_registry_is_lazy_and_checks_options_once() -> None:
    reg: Registry[object] = Registry("thing")
    reg.register("frac", "fractions:Fraction")
    reg.register("missing", "parc.no_such_module:X")
    assert "frac" in reg and "FRAC" in reg and list(reg) == ["frac", "missing"]
    assert reg.create("frac", 1, 2) == 0.5
    with pytest.raises(ConfigError, match=r"thing 'nope': unknown kind; expected one of frac, missing"):
        reg.create("nope")
    with pytest.raises(ConfigError, match=r"thing 'missing': cannot load parc.no_such_module:X"):
        reg.create("missing")
    with pytest.raises(KeyError):
        reg["nope"]


def test_sinks_and_resamplings_are_registries() -> None:
    from parc.recognition.resampling import RESAMPLINGS
    from parc.sinks.registry import SINKS, open_sink

    assert isinstance(SINKS, Registry) and set(SINKS) >= {"jsonl", "rerun", "ros2", "video"}
    assert isinstance(RESAMPLINGS, Registry) and set(RESAMPLINGS) == {"systematic", "multinomial", "optimal"}
    with pytest.raises(ConfigError, match=r"sink jsonl:x.jsonl: bad option 'nonsense'"):
        open_sink("x.jsonl?nonsense=1")


def test_one_suffix_table_for_videos(tmp_path: Path) -> None:
    # `-o out.m4v` is a video file for the runtime's lock and for the sink registry alike
    from parc.media import FILE_SINK_SUFFIXES, VIDEO_READ_SUFFIXES, VIDEO_WRITE_SUFFIXES
    from parc.runtime import sink_output_path

    assert set(VIDEO_WRITE_SUFFIXES) <= set(VIDEO_READ_SUFFIXES) and set(VIDEO_WRITE_SUFFIXES) <= set(
        FILE_SINK_SUFFIXES
    )
    assert sink_output_path(str(tmp_path / "out.m4v")) == tmp_path / "out.m4v"
    pytest.importorskip("cv2")
    from parc.sinks.registry import open_sink

    sink = open_sink(str(tmp_path / "out.m4v"))
    assert type(sink).__name__ == "VideoSink"
    sink.close()


def test_one_recognizer_spec_type() -> None:
    import parc.bench.specs as bench_specs
    from parc.config import RecognizerConfig
    from parc.recognition.factory import RecognizerSpec

    assert bench_specs.RecognizerSpec is RecognizerSpec
    rc = RecognizerConfig("pf:300:bootstrap")
    assert isinstance(rc.spec, RecognizerSpec) and rc.spec.n_particles == 300 and rc.spec.label == "pf:300:bootstrap"
    with pytest.raises(ConfigError, match="recognizer 'magic'"):
        RecognizerConfig("magic")


def test_the_simulator_is_a_declared_capability() -> None:
    from parc.sim import SimSource, SimulatedSource, marker_settings
    from parc.sources.folder import open_folder

    src = SimSource("teadomain", 1, seed=0, width=64, height=48, fps=5)
    frame = next(iter(src))
    assert isinstance(src, SimulatedSource)
    assert frame.ground_truth is not None and frame.ground_truth["goal"] == src.sequences[0].goal
    assert marker_settings({}, src.library, src) == src.detector_settings()
    assert marker_settings({"palette": "sim", "min_area": 4}, src.library)["min_area"] == 4
    assert not isinstance(open_folder, SimulatedSource)


def test_bag_writer_aborts_cleanly(tmp_path: Path) -> None:
    pytest.importorskip("rosbags")
    from parc.errors import SinkError
    from parc.sim import SimSource
    from parc.sinks.bag import BagWriter

    frames = list(SimSource("teadomain", 1, seed=0, width=64, height=48, fps=5))[:3]
    out = tmp_path / "run.mcap"
    with BagWriter(out) as w:
        for f in frames:
            w.write(f)
    assert out.is_file() and w.count == 3
    bad = tmp_path / "bad.mcap"
    with pytest.raises(SinkError, match="not after the previous frame"), BagWriter(bad) as w2:
        w2.write(frames[1])
        w2.write(frames[0])
    assert not bad.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".parc-bag-")]
