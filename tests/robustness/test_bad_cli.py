"""Bad command-line options of every command: exit 2, one line on stderr, nothing changed.

Each case runs in a sandbox holding a user's file (``precious.txt``, one line without a
newline) and an empty folder (``data``); ``{precious}`` and ``{data}`` in a case stand for them.
Every refusal must come before any episode, render or training starts, and leave the sandbox
exactly as it was.
"""

from __future__ import annotations

import sys

import pytest
from conftest import assert_refused, changed, run_cli, snapshot

LINUX = sys.platform.startswith("linux")

EVAL = ["eval", "custom", "--scenarios", "paper-1", "--policy", "rule", "--trials", "1"]

# (id, argv, phrase in the one-line error)
CASES: list[tuple[str, list[str], str]] = [
    # route
    ("route-seed-negative", ["route", "default", "--seed", "-1"], "--seed: must be >= 0"),
    ("route-seed-text", ["route", "default", "--seed", "abc"], "expected a whole number"),
    ("route-seed-huge", ["route", "default", "--seed", "1" + "0" * 12], "must be <= 4294967295"),
    ("route-policy-bogus", ["route", "default", "--policy", "bogus"], "unknown policy 'bogus'"),
    ("route-policy-two", ["route", "default", "--policy", "rule,heatmap"], "takes one name"),
    ("route-policy-empty", ["route", "default", "--policy", ","], "at least one name"),
    ("route-json-ext", ["route", "default", "--json", "out/ep.txt"], "expected a .json"),
    ("route-json-under-file", ["route", "default", "--json", "{precious}/ep.json"], "is a file"),
    ("route-json-folder", ["route", "default", "--json", "{data}"], "expected a .json"),
    ("route-video-ext", ["route", "default", "--video", "out/ep.avi"], "expected a .mp4 or .gif"),
    ("route-picture-none", ["route", "default", "--picture", "out/ep"], "no extension"),
    ("route-weights-missing", ["route", "default", "--weights", "nowhere"], "no such folder"),
    ("route-perception", ["route", "default", "--perception", "xray"], "invalid choice: 'xray'"),
    ("route-loop-both", ["route", "default", "--loop", "both"], "invalid choice: 'both'"),
    ("route-no-scenario", ["route"], "the following arguments are required: scenario"),
    (
        "route-retry-fallback-no-weights",
        [
            "route",
            "default",
            "--policy",
            "rule",
            "--retry-fallback",
            "heatmap",
            "--weights",
            "{data}",
        ],
        "--retry-fallback heatmap: no heatmap weights",
    ),
    (
        "route-open-retry-budget",
        ["route", "default", "--loop", "open", "--retry-budget", "3"],
        "--retry-budget applies to the closed loop only",
    ),
    (
        "route-weights-unused",
        ["route", "default", "--policy", "rule", "--weights", "{data}"],
        "no learned policy here uses it (rule, no learned fallback)",
    ),
    ("route-json-empty", ["route", "default", "--json", ""], "--json: expected a path"),
    # demo
    ("demo-out-dot", ["demo", "--out", "."], "expected a file prefix"),
    ("demo-out-under-file", ["demo", "--out", "{precious}/demo"], "is a file"),
    ("demo-seed-negative", ["demo", "--seed", "-5"], "--seed: must be >= 0"),
    ("demo-scenario", ["demo", "--scenario", "nope"], "unknown scenario 'nope'"),
    (
        "demo-far-off-fallback-no-weights",
        ["demo", "--policy", "rule", "--far-off-fallback", "heatmap", "--weights", "{data}"],
        "--far-off-fallback heatmap: no heatmap weights",
    ),
    (
        "demo-ground-truth-min-confidence",
        ["demo", "--perception", "ground_truth", "--min-confidence", "0.5"],
        "--min-confidence has no effect with --perception ground_truth",
    ),
    (
        "demo-open-retry-fallback",
        ["demo", "--loop", "open", "--retry-fallback", "rule"],
        "--retry-fallback applies to the closed loop only",
    ),
    # scene, plan
    ("scene-seed-negative", ["scene", "default", "--seed", "-1"], "--seed: must be >= 0"),
    ("scene-out-ext", ["scene", "default", "--out", "out/scene.txt"], "expected a .png or"),
    ("scene-out-under-file", ["scene", "default", "--out", "{precious}/s.png"], "is a file"),
    ("plan-seed-negative", ["plan", "default", "--seed", "-1"], "--seed: must be >= 0"),
    ("plan-seed-float", ["plan", "default", "--seed", "1.5"], "expected a whole number"),
    # eval
    ("eval-workers-0", [*EVAL, "--workers", "0"], "--workers: must be >= 1"),
    ("eval-workers-negative", [*EVAL, "--workers", "-2"], "--workers: must be >= 1"),
    ("eval-trials-0", [*EVAL[:-2], "--trials", "0"], "--trials: must be >= 1"),
    ("eval-policy-bogus", ["eval", "table1", "--policy", "bogus"], "unknown policy 'bogus'"),
    ("eval-policies-option", ["eval", "table1", "--policies", "bogus"], "unrecognized arguments"),
    ("eval-count-0", ["eval", "random", "--count", "0"], "--count: must be >= 1"),
    ("eval-fixtures-99", ["eval", "random", "--fixtures", "1-99"], "HI <= 7"),
    ("eval-fixtures-reversed", ["eval", "random", "--fixtures", "6-2"], "LO <= HI"),
    ("eval-fixtures-text", ["eval", "random", "--fixtures", "many"], "expected LO-HI"),
    ("eval-out-file", [*EVAL, "--out", "{precious}"], "is a file; --out names a folder"),
    ("eval-count-huge", ["eval", "random", "--count", "10" * 6, "--list"], "at most 1,000,000"),
    ("eval-trials-huge", [*EVAL[:-2], "--trials", "10" * 6, "--list"], "at most 1,000,000"),
    (
        "eval-fallback-no-weights",
        [*EVAL, "--far-off-fallback", "regression", "--weights", "{data}", "--out", "out/e"],
        "--far-off-fallback regression: no regression weights",
    ),
    ("eval-no-suite", ["eval"], "name a suite"),
    ("eval-custom-bare", ["eval", "custom"], "needs --scenarios"),
    ("eval-scenario-unknown", ["eval", "custom", "--scenarios", "nope"], "unknown scenario"),
    ("eval-cable-unknown", [*EVAL, "--cables", "hose"], "unknown cable preset 'hose'"),
    ("eval-seed-negative", [*EVAL, "--seed", "-1"], "--seed: must be >= 0"),
    ("eval-perception", [*EVAL, "--perception", "xray"], "invalid choice: 'xray'"),
    # eval: options that would be ignored
    ("eval-count-table1", ["eval", "table1", "--count", "5"], "--count applies to the random"),
    ("eval-count-custom", [*EVAL, "--count", "5"], "custom has a fixed set of scenarios"),
    ("eval-fixtures-hard", ["eval", "hard", "--fixtures", "2-3"], "to the random suite only"),
    ("eval-fixtures-table2", ["eval", "table2", "--fixtures", "3"], "to the random suite only"),
    (
        "eval-scenarios-random",
        ["eval", "random", "--scenarios", "paper-1", "--list"],
        "--scenarios does not apply to the random suite",
    ),
    ("eval-ray-address-local", [*EVAL, "--ray-address", "auto"], "needs --backend ray"),
    (
        "eval-workers-inline",
        [*EVAL, "--backend", "inline", "--workers", "2"],
        "--workers does not apply to --backend inline",
    ),
    (
        "eval-workers-ray-cluster",
        [*EVAL, "--backend", "ray", "--ray-address", "auto", "--workers", "2"],
        "a Ray cluster (--ray-address) has its own",
    ),
    ("eval-out-empty", [*EVAL, "--out", ""], "--out: expected a path, got ''"),
    ("eval-out-empty-list", [*EVAL, "--out", "", "--list"], "--out: expected a path"),
    (
        "eval-open-retry-budget",
        [*EVAL, "--loop", "open", "--retry-budget", "3"],
        "--retry-budget applies to the closed loop only, not --loop open",
    ),
    (
        "eval-open-no-confirm-route",
        [*EVAL, "--loop", "open", "--no-confirm-route"],
        "--no-confirm-route applies to the closed loop only",
    ),
    (
        "eval-ground-truth-min-confidence",
        [*EVAL, "--perception", "ground_truth", "--min-confidence", "0"],
        "--min-confidence has no effect with --perception ground_truth",
    ),
    ("eval-weights-unused", [*EVAL, "--weights", "{data}"], "no learned policy here uses it"),
    ("eval-throughput-suite", ["eval", "--throughput", "table1"], "a suite name does not apply"),
    (
        "eval-throughput-fallback",
        ["eval", "--throughput", "--retry-fallback", "rule"],
        "--retry-fallback does not apply",
    ),
    (
        "eval-throughput-no-force-limit",
        ["eval", "--throughput", "--no-force-limit"],
        "--no-force-limit does not apply",
    ),
    (
        "eval-throughput-two-policies",
        ["eval", "--throughput", "--policy", "rule,heatmap"],
        "--throughput times one policy",
    ),
    (
        "eval-throughput-out",
        ["eval", "--throughput", "--out", "out/t"],
        "--throughput runs its own fixed set (paper-1..4, 1 and 2 local workers): --out",
    ),
    # report
    ("report-missing", ["report", "nowhere"], "no results file"),
    ("report-foreign-file", ["report", "{precious}"], "not a cableroute results file"),
    ("report-empty-folder", ["report", "{data}"], "no results file"),
    ("report-out-file", ["report", "{data}", "--out", "{precious}"], "is a file"),
    ("report-readme-alone", ["report", "{data}", "--readme", "{precious}"], "give --summary too"),
    # record
    (
        "record-fps-0",
        ["record", "out/rec", "--sim", "default", "--fps", "0"],
        "--fps: must be >= 0.1",
    ),
    ("record-frames-0", ["record", "out/rec", "--sim", "default", "--frames", "0"], "must be >= 1"),
    ("record-fps-tiny", ["record", "out/rec", "--sim", "default", "--fps", "1e-9"], ">= 0.1"),
    ("record-seed-negative", ["record", "out/rec", "--sim", "default", "--seed", "-1"], ">= 0"),
    ("record-out-file", ["record", "{precious}", "--sim", "default"], "is a file"),
    ("record-no-source", ["record", "out/rec"], "give exactly one source"),
    (
        "record-route-bogus",
        ["record", "out/rec", "--sim", "default", "--route", "bogus"],
        "unknown policy 'bogus'",
    ),
    (
        "record-route-board",
        ["record", "out/rec", "--sim", "default", "--route", "rule", "--board"],
        "--board is for calibration recordings",
    ),
    (
        "record-camera-nan",
        ["record", "out/rec", "--sim", "default", "--camera-position", "0", "0", "nan"],
        "expected a finite number",
    ),
    (
        "record-camera-far",
        ["record", "out/rec", "--sim", "default", "--camera-position", "1e300", "0", "1"],
        "camera.position[0]: must be in [-5, 5] m, got 1e+300",
    ),
    (
        "record-camera-in-table",
        ["record", "out/rec", "--sim", "default", "--camera-position", "0", "0", "0.01"],
        "--camera-position/--camera-target: default.toml: camera.position[2]",
    ),
    (
        "record-camera-target-equal",
        ["record", "out/rec", "--sim", "default", "--camera-target", "0", "0", "0.9"]
        + ["--camera-position", "0", "0", "0.9"],
        "must differ from camera.position",
    ),
    # calibrate
    ("calibrate-missing", ["calibrate", "nowhere"], "not a recording folder"),
    ("calibrate-not-a-recording", ["calibrate", "{data}"], "missing camera.json"),
    ("calibrate-frames-0", ["calibrate", "{data}", "--frames", "0"], "--frames: must be >= 1"),
    ("calibrate-board-ext", ["calibrate", "--make-board", "out/b.txt"], "expected a .pdf or .png"),
    (
        "calibrate-board-huge",
        [
            "calibrate",
            "--make-board",
            "out/b.png",
            "--square",
            "1",
            "--marker",
            "0.9",
            "--dpi",
            "1200",
        ],
        "at most 400,000,000 px",
    ),
    (
        "calibrate-board-marker-tiny",
        ["calibrate", "--make-board", "out/b.png", "--marker", "0.0001"],
        "markers are too small to draw",
    ),
    ("calibrate-square", ["calibrate", "{data}", "--square", "-1"], "--square: must be > 0"),
    ("calibrate-out-ext", ["calibrate", "{data}", "--out", "cam.yaml"], "expected a .json"),
    # perceive
    ("perceive-missing", ["perceive", "nowhere"], "no such recording folder"),
    ("perceive-frames-0", ["perceive", "{data}", "--frames", "0"], "--frames: must be >= 1"),
    ("perceive-video-ext", ["perceive", "{data}", "--video", "v.avi"], "expected a .mp4 or .gif"),
    ("perceive-out-file", ["perceive", "{data}", "--out", "{precious}"], "is a file"),
    (
        "perceive-not-a-recording",
        ["perceive", "{data}", "--scenario", "default"],
        "missing camera.json",
    ),
    (
        "perceive-live-no-camera-json",
        ["perceive", "--realsense", "--scenario", "default"],
        "--realsense needs --camera-json",
    ),
    # train
    (
        "train-clips-negative",
        ["train", "record-segmentation", "--out", "out/seg", "--clips", "-1"],
        "--clips: must be >= 1",
    ),
    (
        "train-seg-no-data",
        ["train", "segmentation", "--data", "nowhere", "--out", "out/unet"],
        "not a segmentation data set",
    ),
    (
        "train-seg-lr-0",
        ["train", "segmentation", "--data", "{data}", "--out", "out/unet", "--lr", "0"],
        "--lr: must be > 0",
    ),
    (
        "train-seg-frames-missing",
        ["train", "segmentation", "--frames", "nowhere", "--out", "out/unet"],
        "nowhere",
    ),
    (
        "train-seg-data-and-frames",
        ["train", "segmentation", "--data", "{data}", "--frames", "{data}", "--out", "out/u"],
        "not allowed with argument",
    ),
    (
        "train-seg-epochs-negative",
        ["train", "segmentation", "--frames", "{data}", "--out", "out/u", "--epochs", "-1"],
        "--epochs: must be >= 0",
    ),
    (
        "train-seg-hsv-text",
        ["train", "segmentation", "--frames", "{data}", "--hsv", "0", "10", "x", "50"],
        "expected a whole number",
    ),
    (
        "train-seg-p-hue",
        ["train", "segmentation", "--data", "{data}", "--out", "out/u", "--p-hue", "1.5"],
        "--p-hue: must be <= 1",
    ),
    (
        "train-synth-frames-0",
        ["train", "synth-segmentation", "--out", "out/dr", "--frames", "0"],
        "--frames: must be >= 1",
    ),
    ("train-synth-out-file", ["train", "synth-segmentation", "--out", "{precious}"], "is a file"),
    (
        "train-synth-size-16",
        ["train", "synth-segmentation", "--out", "out/dr", "--size", "16", "16"],
        "--size: must be >= 32",
    ),
    (
        "train-prim-no-data",
        ["train", "primitives", "nowhere", "--out", "out/prim"],
        "not a primitive dataset",
    ),
    (
        "train-prim-canvas",
        ["train", "primitives", "{data}", "--canvas-size", "30"],
        "multiple of 4",
    ),
    ("train-prim-seed", ["train", "primitives", "{data}", "--seed", "-1"], "--seed: must be >= 0"),
    ("train-out-file", ["train", "primitives", "{data}", "--out", "{precious}"], "is a file"),
    ("train-out-empty", ["train", "primitives", "{data}", "--out", ""], "expected a path"),
    (
        "train-seg-hsv-data",
        [
            "train",
            "segmentation",
            "--data",
            "{data}",
            "--out",
            "out/u",
            "--hsv",
            "0",
            "9",
            "9",
            "9",
        ],
        "--hsv labels frames: it applies to --frames, or to --data with --make-masks",
    ),
    (
        "train-seg-every-make-masks",
        [
            "train",
            "segmentation",
            "--data",
            "{data}",
            "--out",
            "out/u",
            "--make-masks",
            "--every",
            "2",
        ],
        "--every applies to --frames only",
    ),
    (
        "train-seg-gt-data",
        ["train", "segmentation", "--data", "{data}", "--out", "out/u", "--gt", "{data}"],
        "--gt applies to --frames only",
    ),
    (
        "train-seg-background-data",
        ["train", "segmentation", "--data", "{data}", "--out", "out/u", "--background", "median"],
        "--background applies to --frames only",
    ),
    (
        "train-seg-repeats-frames",
        ["train", "segmentation", "--frames", "{data}", "--out", "out/u", "--repeats", "2"],
        "--repeats applies to --data only",
    ),
    (
        "train-seg-no-resume-frames",
        ["train", "segmentation", "--frames", "{data}", "--out", "out/u", "--no-resume"],
        "--no-resume applies to --data only",
    ),
    (
        "train-seg-workers-frames",
        ["train", "segmentation", "--frames", "{data}", "--out", "out/u", "--workers", "4"],
        "--workers applies to --data only",
    ),
    (
        "train-pipeline-eval-count",
        ["train", "pipeline", "--out", "out/p", "--suites", "table1", "--eval-count", "5"],
        "--eval-count applies to the random and hard suites; --suites is table1",
    ),
    (
        "train-pipeline-eval-trials",
        ["train", "pipeline", "--out", "out/p", "--suites", "hard", "--eval-trials", "2"],
        "--eval-trials applies to the table1 and table2 suites",
    ),
    (
        "train-pipeline-workers-ray",
        ["train", "pipeline", "--out", "out/p", "--ray-address", "auto", "--workers", "4"],
        "--workers does not apply to the Ray cluster",
    ),
    # segment
    ("segment-missing", ["segment", "nowhere"], "nowhere not found"),
    ("segment-empty-folder", ["segment", "{data}"], "no images"),
    ("segment-not-an-image", ["segment", "{precious}"], "neither an image nor a video"),
    ("segment-gt-missing", ["segment", "{data}", "--gt", "nowhere"], "nowhere"),
    ("segment-width-0", ["segment", "{data}", "--cable-width", "0"], "--cable-width: must be > 0"),
    ("segment-width-nan", ["segment", "{data}", "--cable-width", "nan"], "finite number"),
    ("segment-threshold-0", ["segment", "{data}", "--threshold", "0"], "--threshold: must be > 0"),
    ("segment-every-0", ["segment", "{data}", "--every", "0"], "--every: must be >= 1"),
    ("segment-threads-text", ["segment", "{data}", "--threads", "two"], "expected a whole number"),
    ("segment-scales", ["segment", "{data}", "--scales", "many"], "invalid choice: 'many'"),
    # annotate
    ("annotate-seeds-reversed", ["annotate", "--out", "out/a", "--seeds", "5:2"], "START < END"),
    ("annotate-seeds-negative", ["annotate", "--out", "out/a", "--seeds=-3:2"], "0 <= START"),
    ("annotate-seeds-text", ["annotate", "--out", "out/a", "--seeds", "x"], "N or START:END"),
    ("annotate-workers-0", ["annotate", "--out", "out/a", "--workers", "0"], "must be >= 1"),
    ("annotate-advance", ["annotate", "--out", "out/a", "--advance-prob", "2"], "must be <= 1"),
    (
        "annotate-visit-weights",
        ["annotate", "--out", "out/a", "--visit-policy", "heatmap", "--visit-weights", "nowhere"],
        "no such folder",
    ),
    (
        "annotate-visit-weights-rule",
        ["annotate", "--out", "out/a", "--visit-weights", "{data}"],
        "--visit-weights is for a learned --visit-policy",
    ),
    (
        "annotate-workers-ray-cluster",
        ["annotate", "--out", "out/a", "--ray-address", "auto", "--workers", "3"],
        "--workers does not apply to the Ray cluster at --ray-address auto",
    ),
    ("annotate-out-empty", ["annotate", "--out", ""], "--out: expected a path, got ''"),
    ("annotate-out-file", ["annotate", "--out", "{precious}"], "is a file"),
    (
        "annotate-seeds-huge",
        ["annotate", "--out", "out/a", "--seeds", "10" * 7],
        "at most 1,000,000",
    ),
    (
        "annotate-seeds-held-out",
        ["annotate", "--out", "out/a", "--seeds", "999990:1000002"],
        "seeds 1000000..1000001 are held out for the 'hard' evaluation",
    ),
    (
        "annotate-route-fraction",
        ["annotate", "--out", "out/a", "--route-fraction", "0.9:0.1"],
        "0 < MIN <= MAX < 1",
    ),
    (
        "annotate-visit-no-weights",
        ["annotate", "--out", "out/a", "--visit-policy", "heatmap", "--visit-weights", "{data}"],
        "no heatmap weights",
    ),
    # the entry point
    ("no-command", [], "the following arguments are required: command"),
    ("bogus-command", ["fly"], "invalid choice: 'fly'"),
]

if LINUX:
    CASES += [
        ("route-json-proc", ["route", "default", "--json", "/proc/cr/ep.json"], "cannot write"),
        ("eval-out-proc", [*EVAL, "--out", "/proc/cr-eval"], "cannot write"),
    ]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_option_is_refused(case, sandbox, capsys):
    _, argv, phrase = case
    precious = sandbox / "precious.txt"
    precious.write_text("a user's line without a newline")
    (sandbox / "data").mkdir()
    args = [a.format(precious=precious, data=sandbox / "data") for a in argv]
    before = snapshot(sandbox)
    assert_refused(run_cli(args, capsys), phrase)
    assert changed(before, snapshot(sandbox), allowed=()) == []


DEEP = "[" * 100_000 + "]" * 100_000

# (id, file written in the data folder, its content, argv, phrase)
JSON_FILES = [
    ("camera-json-list", "camera.json", "[1]", ["calibrate", "{data}"], "expected a JSON object"),
    ("camera-json-deep", "camera.json", DEEP, ["calibrate", "{data}"], "not valid JSON"),
    (
        "camera-json-binary",
        "camera.json",
        "\udcff",
        ["perceive", "{data}", "--scenario", "default"],
        "not valid JSON",
    ),
    ("dataset-meta-list", "meta.json", "[1]", ["train", "primitives", "{data}"], "a JSON object"),
    ("dataset-meta-deep", "meta.json", DEEP, ["train", "primitives", "{data}"], "cannot read"),
    (
        "weights-json-deep",
        "heatmap.json",
        DEEP,
        ["route", "default", "--policy", "heatmap", "--weights", "{data}"],
        "cannot read",
    ),
]


@pytest.mark.parametrize("case", JSON_FILES, ids=[c[0] for c in JSON_FILES])
def test_bad_json_file_is_refused(case, sandbox, capsys):
    _, name, content, argv, phrase = case
    (sandbox / "data").mkdir()
    (sandbox / "data" / name).write_bytes(content.encode("utf-8", "surrogateescape"))
    args = [a.format(data=sandbox / "data") for a in argv]
    before = snapshot(sandbox)
    assert_refused(run_cli(args, capsys), phrase)
    assert changed(before, snapshot(sandbox), allowed=()) == []
