"""The runtime path never imports evaluation code: every module of the runtime packages, imported
in a fresh interpreter, leaves kinetrack.evaluation, kinetrack.bench and scikit-learn out of
sys.modules; and the shipped models load and run with scikit-learn made unimportable."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

RUNTIME_PACKAGES = (
    "source",
    "io",
    "calibrate",
    "estimate",
    "analyse",
    "present",
    "serve",
    "session",
    "formats",
)
RUNTIME_MODULES = ("cli", "constants", "errors", "paths", "wire", "wire_imu")
FORBIDDEN = ("kinetrack.evaluation", "kinetrack.bench", "sklearn")


def run_python(code: str) -> dict:
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_runtime_modules_import_no_evaluation_code():
    res = run_python(
        f"""
        import importlib, json, pkgutil, sys
        import kinetrack
        forbidden = {FORBIDDEN!r}
        names = ["kinetrack." + m for m in {RUNTIME_MODULES!r}]
        for pkg in {RUNTIME_PACKAGES!r}:
            try:
                mod = importlib.import_module("kinetrack." + pkg)
            except ModuleNotFoundError as exc:
                if exc.name == "kinetrack." + pkg:
                    continue  # a package not in this tree (e.g. serve before it exists)
                raise
            names.append(mod.__name__)
            if hasattr(mod, "__path__"):
                names += [
                    m.name for m in pkgutil.walk_packages(mod.__path__, mod.__name__ + ".", onerror=lambda n: None)
                ]
        culprits, errors = {{}}, {{}}
        imported = []
        for name in names:
            try:
                importlib.import_module(name)
            except Exception as exc:  # reported below, after the check this test is for
                errors[name] = repr(exc)
                continue
            imported.append(name)
            for f in forbidden:
                if f not in culprits and any(m == f or m.startswith(f + ".") for m in sys.modules):
                    culprits[f] = name
        print(json.dumps({{"imported": imported, "culprits": culprits, "errors": errors}}))
        """
    )
    assert "kinetrack.analyse.falls" in res["imported"] and "kinetrack.io.recording" in res["imported"]
    assert len(res["imported"]) > 40
    assert res["culprits"] == {}, f"runtime modules pull in evaluation code: {res['culprits']}"
    assert res["errors"] == {}, f"runtime modules that do not import: {res['errors']}"


def test_shipped_models_load_and_run_without_scikit_learn():
    res = run_python(
        """
        import json, sys
        import numpy as np

        class NoSklearn:
            def find_spec(self, name, path=None, target=None):
                if name == "sklearn" or name.startswith("sklearn."):
                    raise ImportError("scikit-learn is blocked in this test")
                return None

        sys.meta_path.insert(0, NoSklearn())
        from kinetrack.analyse import activity_recognition, falls

        t = np.arange(0, 60, 0.01)
        acc = np.tile([0.0, 0.0, 9.80665], (len(t), 1))
        acc[3000:3010, 2] += 40.0  # an impact-like spike
        gyr = np.zeros((len(t), 3))
        fm = falls.load_model()
        am = activity_recognition.load_model()
        res = falls.detect_falls(t, acc, gyr)
        act = activity_recognition.recognise_activities(t, acc, gyr)
        print(json.dumps({
            "falls_features": len(falls.FEATURE_NAMES),
            "fall_candidates": int(len(res.candidate_time_s)),
            "labels": int(len(act.label)),
            "sklearn": any(m.startswith("sklearn") for m in sys.modules),
            "models": [type(fm).__name__, type(am).__name__],
        }))
        """
    )
    assert res["sklearn"] is False
    assert res["models"] == ["TreeModel", "TreeModel"]
    assert res["labels"] == 6000  # one label per sample
    assert res["fall_candidates"] >= 1  # the spike is a candidate, scored by the shipped model
