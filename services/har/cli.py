"""``tandem har``: train, evaluate, cross-validate, plot, record, generate streams, evaluate
them."""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any, TextIO

from tandem.config import BusConfig
from tandem.errors import CONFIGURATION_EXIT
from tandem.human.population import SPREADS
from tandem.recordings import write_native

from .dataset import load_dataset
from .errors import HarError
from .evaluation import UNKNOWN, EvaluationReport, evaluate, leave_one_wearer_out
from .modelfile import load_models, save_models
from .stacking import DecisionConfig, train_with_decision
from .training import TrainingConfig, train

__all__ = ["ProgressBar", "format_evaluation", "format_stream_report", "parse_persons", "register"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Adds the ``har`` command and its subcommands to a command line's subparsers."""
    har = subparsers.add_parser("har", help="wearable gesture recognition: models and data")
    commands = har.add_subparsers(dest="har_command", required=True, metavar="COMMAND")

    training = commands.add_parser("train", help="train models from a folder per gesture")
    training.add_argument(
        "data", help="folder with one sub-folder of recordings (text, MCAP, ROS 2 bags) per gesture"
    )
    training.add_argument("--out", required=True, help="model file to write (.npz)")
    _data_options(training)
    training.set_defaults(handler=_train)

    evaluation = commands.add_parser("evaluate", help="stream recordings through a model")
    evaluation.add_argument("models", help="model file")
    evaluation.add_argument("data", help="folder with one sub-folder of recordings per gesture")
    evaluation.add_argument("--classes", help="comma-separated gestures (default: the models')")
    evaluation.add_argument("--json", action="store_true", help="print JSON")
    _topic_option(evaluation)
    evaluation.set_defaults(handler=_evaluate)

    crossval = commands.add_parser(
        "crossval", help="leave-one-wearer-out: train without each wearer, test on them"
    )
    crossval.add_argument("data", help="folder with one sub-folder of recordings per gesture")
    _data_options(crossval)
    crossval.add_argument("--json", action="store_true", help="print JSON")
    crossval.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="folds run at once, in that many processes of one thread each (default: 1)",
    )
    crossval.set_defaults(handler=_crossval)

    plot = commands.add_parser("plot", help="draw expected curves with one-sigma bands")
    plot.add_argument("models", help="model file")
    plot.add_argument("--out", required=True, help="PNG file to write")
    plot.set_defaults(handler=_plot)

    recording = commands.add_parser("record", help="record a wearable from the bus")
    recording.add_argument("--wearer", required=True, help="wearer whose stream to record")
    recording.add_argument("--out", required=True, help="native recording file to write")
    recording.add_argument("--duration", type=float, help="stop after this long [s]")
    recording.set_defaults(handler=_record)

    generation = commands.add_parser(
        "generate",
        help="write continuous streams of simulated persons at work, with their ground truth",
    )
    generation.add_argument("--persons", required=True, help="person ids, A-B or A")
    generation.add_argument(
        "--spread", choices=SPREADS, default="train", help="population spread (docs/human.md)"
    )
    generation.add_argument(
        "--minutes", type=float, default=5.0, help="at least this long per person [min]"
    )
    generation.add_argument("--seed", type=int, default=0, help="seed of the cell and idling")
    generation.add_argument("--out", required=True, help="folder to write into")
    generation.set_defaults(handler=_generate)

    streams = commands.add_parser(
        "evaluate-stream", help="stream generated streams through a model, score the events"
    )
    streams.add_argument(
        "paths", nargs="+", metavar="[MODEL] DIR", help="model file (default: the shipped one)"
    )
    streams.add_argument(
        "--no-mounting",
        action="store_true",
        help="no estimate of the sensor's rotation on the wrist (the sensor as worn in training)",
    )
    streams.add_argument("--json", action="store_true", help="print JSON")
    streams.set_defaults(handler=_evaluate_stream)


def _topic_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--topic", help="the IMU topic of MCAP files and ROS 2 bags (needed if they have several)"
    )


def _data_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--classes", help="comma-separated gestures (default: every folder)")
    _topic_option(parser)
    parser.add_argument("--rate", type=float, default=32.0, help="model sample rate [Hz]")
    parser.add_argument("--seed", type=int, default=0, help="seed of EM and subsets")
    parser.add_argument(
        "--calibration",
        type=float,
        default=TrainingConfig.calibration_s,
        help="rest estimate at the start of each stream for the orientation normalisation "
        "[s]; 0: none (default: %(default)s)",
    )
    parser.add_argument(
        "--decision",
        action="store_true",
        help="add a decision layer, trained on windows of held-out training wearers",
    )
    parser.add_argument(
        "--turned",
        action="store_true",
        help="with --decision: a turned layer too, for a sensor mounted otherwise than in "
        "training (it also takes idle motion for gestures there)",
    )


def _classes(arguments: argparse.Namespace) -> list[str] | None:
    if not arguments.classes:
        return None
    return [name.strip() for name in arguments.classes.split(",") if name.strip()]


class ProgressBar:
    """Progress on standard error (or ``stream``): a one-line bar redrawn in place on a
    terminal; elsewhere (a pipe, a file) a line at every tenth of the way."""

    def __init__(self, title: str, width: int = 30, stream: TextIO | None = None) -> None:
        self.title = title
        self.width = width
        self.stream = stream
        self._tenths = -1

    def __call__(self, done: int, total: int, what: str = "") -> None:
        stream = self.stream or sys.stderr
        if not stream.isatty():
            tenths = 10 * done // max(total, 1)
            if tenths > self._tenths:
                self._tenths = tenths
                print(f"{self.title}: {done}/{total} {what}".rstrip(), file=stream)
            return
        filled = round(self.width * done / max(total, 1))
        bar = "#" * filled + "." * (self.width - filled)
        end = "\n" if done >= total else ""
        print(f"\r{self.title} [{bar}] {done}/{total} {what:<20}", end=end, file=stream)


def _train(arguments: argparse.Namespace) -> int:
    try:
        examples = load_dataset(
            arguments.data, _classes(arguments), ProgressBar("reading"), arguments.topic
        )
        groups = defaultdict(list)
        wearers = defaultdict(list)
        for example in examples:
            groups[example.label].append(example.recording)
            wearers[example.label].append(example.wearer)
        config = TrainingConfig(
            rate_hz=arguments.rate, seed=arguments.seed, calibration_s=arguments.calibration
        )
        metadata = {"source": str(Path(arguments.data))}
        if arguments.decision:
            models = train_with_decision(
                groups,
                wearers,
                config,
                DecisionConfig(turned=arguments.turned),
                ProgressBar("training"),
                metadata,
            )
        else:
            models = train(groups, config, ProgressBar("training"), metadata)
        save_models(arguments.out, models)
    except (HarError, OSError) as error:
        print(f"tandem har train: {error}", file=sys.stderr)
        return CONFIGURATION_EXIT
    for model in models.models:
        print(
            f"{model.label}: {model.duration_s:.2f} s, components {model.components}, "
            f"threshold {model.threshold:.2f}"
        )
    print(f"wrote {arguments.out}")
    return 0


def _evaluate(arguments: argparse.Namespace) -> int:
    try:
        models = load_models(arguments.models)
        examples = load_dataset(
            arguments.data,
            _classes(arguments) or list(models.labels),
            ProgressBar("reading"),
            arguments.topic,
        )
        report = evaluate(models, examples, ProgressBar("streaming"))
    except HarError as error:
        print(f"tandem har evaluate: {error}", file=sys.stderr)
        return CONFIGURATION_EXIT
    print(json.dumps(report.to_dict(), indent=2) if arguments.json else format_evaluation(report))
    return 0


def _crossval(arguments: argparse.Namespace) -> int:
    try:
        examples = load_dataset(
            arguments.data, _classes(arguments), ProgressBar("reading"), arguments.topic
        )
        config = TrainingConfig(
            rate_hz=arguments.rate, seed=arguments.seed, calibration_s=arguments.calibration
        )
        decision = DecisionConfig(turned=arguments.turned) if arguments.decision else None
        report = leave_one_wearer_out(
            examples, config, ProgressBar("folds"), decision, arguments.jobs
        )
    except HarError as error:
        print(f"tandem har crossval: {error}", file=sys.stderr)
        return CONFIGURATION_EXIT
    print(json.dumps(report.to_dict(), indent=2) if arguments.json else format_evaluation(report))
    return 0


def _plot(arguments: argparse.Namespace) -> int:
    try:
        models = load_models(arguments.models)
        from .plot import plot_models

        plot_models(models, arguments.out)
    except (HarError, OSError, ImportError) as error:
        print(f"tandem har plot: {error}", file=sys.stderr)
        return CONFIGURATION_EXIT
    print(f"wrote {arguments.out}")
    return 0


def _record(arguments: argparse.Namespace) -> int:
    import signal
    import threading

    from .record import record

    stop = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: stop.set())
    try:
        recording = record(
            BusConfig.from_env(), arguments.wearer, arguments.out, arguments.duration, stop
        )
    except (ValueError, OSError) as error:
        print(f"tandem har record: {error}", file=sys.stderr)
        return CONFIGURATION_EXIT
    finally:
        signal.signal(signal.SIGINT, previous)
    print(f"wrote {len(recording.stamps)} samples to {arguments.out}")
    return 0


def parse_persons(text: str) -> range:
    """``A-B`` (or ``A``) as the range of person ids A to B.

    Raises:
        HarError: Not two whole numbers, or B before A.
    """
    first, _, last = text.partition("-")
    try:
        start, stop = int(first), int(last or first)
    except ValueError:
        raise HarError(f"--persons: expected A-B or A (whole numbers), got {text!r}") from None
    if start < 0 or stop < start:
        raise HarError(f"--persons: expected 0 <= A <= B, got {text!r}")
    return range(start, stop + 1)


def _generate(arguments: argparse.Namespace) -> int:
    from tandem.human.errors import HumanError
    from tandem.human.streams import record_stream, truth_path, write_truth

    out = Path(arguments.out)
    try:
        persons = parse_persons(arguments.persons)
        if not 0 < arguments.minutes <= 600:
            raise HarError(
                f"--minutes: expected more than 0 and at most 600, got {arguments.minutes}"
            )
        out.mkdir(parents=True, exist_ok=True)
        for person in persons:
            stream = record_stream(person, arguments.spread, arguments.minutes, arguments.seed)
            path = out / f"{stream.person.name}.csv"
            write_native(path, stream.recording)
            write_truth(truth_path(path), stream.truth)
            print(
                f"{path}: {stream.truth.duration_s / 60:.1f} min, "
                f"{len(stream.truth.gestures)} gestures",
                file=sys.stderr,
            )
    except (HarError, HumanError, OSError) as error:
        print(f"tandem har generate: {error}", file=sys.stderr)
        return CONFIGURATION_EXIT
    print(f"wrote {len(persons)} streams ({arguments.spread} spread) to {out}")
    return 0


def _evaluate_stream(arguments: argparse.Namespace) -> int:
    from .modelfile import DEFAULT_MODELS
    from .mounting import DEFAULT_MOUNTING
    from .streams import evaluate_streams

    if len(arguments.paths) > 2:
        print("tandem har evaluate-stream: expected [MODEL] DIR", file=sys.stderr)
        return CONFIGURATION_EXIT
    model = arguments.paths[0] if len(arguments.paths) == 2 else str(DEFAULT_MODELS)
    try:
        models = load_models(model)
        report = evaluate_streams(
            models,
            arguments.paths[-1],
            ProgressBar("streaming"),
            mounting=None if arguments.no_mounting else DEFAULT_MOUNTING,
        )
    except HarError as error:
        print(f"tandem har evaluate-stream: {error}", file=sys.stderr)
        return CONFIGURATION_EXIT
    report = {"model": model, "mounting": not arguments.no_mounting, **report}
    print(json.dumps(report, indent=2) if arguments.json else format_stream_report(report))
    return 0


def format_stream_report(report: dict[str, Any]) -> str:
    """The figures of :func:`~.streams.evaluate_streams` as text."""

    def number(value: float | None, digits: int = 3) -> str:
        return "-" if value is None else f"{value:.{digits}f}"

    lines = [
        f"{report['streams']} streams ({report['spread']}), {report['minutes']:.1f} min, "
        f"model {report['model']}"
    ]
    for label, counts in report["per_label"].items():
        lines.append(
            f"{label:>10}: {counts['true_events']} true, {counts['detections']} detected, "
            f"truth {counts['truth']}, detections {counts['returned']}"
        )
    for wearer, figures in report["per_person"].items():
        lines.append(
            f"{wearer:>12}: events_f1 {number(figures['events_f1'])}, "
            f"{figures['found']}/{figures['true_events']} found, "
            f"{figures['insertions']} insertions"
        )
    lines.append("confidence: mean, fraction correct, count")
    for row in report["reliability"]:
        lines.append(
            f"  {row['bin'][0]:.1f}-{row['bin'][1]:.1f}: {number(row['mean_confidence'])}, "
            f"{number(row['fraction_correct'])}, {row['count']}"
        )
    lines.append(
        f"events_f1 {number(report['events_f1'])}, insertions per min "
        f"{number(report['insertions_per_min'])}, latency median "
        f"{number(report['latency_ms_median'], 0)} ms, p95 {number(report['latency_ms_p95'], 0)}"
        f" ms, expected calibration error {number(report['expected_calibration_error'])}"
    )
    return "\n".join(lines)


def format_evaluation(report: EvaluationReport) -> str:
    """The report for a person: per-file predictions, confusion matrix, scores."""
    lines = []
    for prediction in report.predictions:
        mark = "ok " if prediction.predicted == prediction.label else "ERR"
        lines.append(
            f"{mark} {Path(prediction.path).name}: {prediction.label} -> {prediction.predicted}"
            f" ({prediction.confidence:.2f}; {len(prediction.events)} events)"
        )
    columns = [*report.labels, UNKNOWN]
    width = max(len(label) for label in columns)
    lines.append("")
    lines.append("confusion (rows: true, columns: predicted)")
    lines.append(" " * (width + 1) + " ".join(f"{name[:6]:>6}" for name in columns))
    for label, row in zip(report.labels, report.confusion, strict=True):
        lines.append(f"{label:>{width}} " + " ".join(f"{value:>6}" for value in row))
    lines.append("")
    for label in report.labels:
        lines.append(
            f"{label:>{width}}: precision {report.precision.get(label, 0.0):.3f}, "
            f"recall {report.recall.get(label, float('nan')):.3f}"
        )
    if report.folds:
        lines.append("")
        lines.append("per held-out wearer")
        for wearer, fold in report.folds.items():
            lines.append(
                f"{wearer:>{width}}: {fold['files']:.0f} files, accuracy {fold['accuracy']:.3f}, "
                f"balanced accuracy {fold['balanced_accuracy']:.3f}"
            )
    lines.append(
        f"accuracy {report.accuracy:.3f}, balanced accuracy {report.balanced_accuracy:.3f}, "
        f"step {report.step_ms_median:.3f} ms per sample (median)"
    )
    return "\n".join(lines)
