"""``tandem har``: train, evaluate, cross-validate, plot, record, generate."""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

from tandem.config import BusConfig
from tandem.errors import CONFIGURATION_EXIT
from tandem.recordings import write_native

from .dataset import load_dataset
from .errors import HarError
from .evaluation import UNKNOWN, EvaluationReport, evaluate, leave_one_wearer_out
from .modelfile import load_models, save_models
from .stacking import DecisionConfig, train_with_decision
from .synthetic import ASSEMBLY_GESTURES, Person, generate
from .training import TrainingConfig, train

__all__ = ["ProgressBar", "format_evaluation", "register"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Adds the ``har`` command and its subcommands to a command line's subparsers."""
    har = subparsers.add_parser("har", help="wearable gesture recognition: models and data")
    commands = har.add_subparsers(dest="har_command", required=True, metavar="COMMAND")

    training = commands.add_parser("train", help="train models from a folder per gesture")
    training.add_argument("data", help="folder with one sub-folder of recordings per gesture")
    training.add_argument("--out", required=True, help="model file to write (.npz)")
    _data_options(training)
    training.set_defaults(handler=_train)

    evaluation = commands.add_parser("evaluate", help="stream recordings through a model")
    evaluation.add_argument("models", help="model file")
    evaluation.add_argument("data", help="folder with one sub-folder of recordings per gesture")
    evaluation.add_argument("--classes", help="comma-separated gestures (default: the models')")
    evaluation.add_argument("--json", action="store_true", help="print JSON")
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
        "generate", help="write synthetic assembly-gesture recordings, a folder per gesture"
    )
    generation.add_argument("--out", required=True, help="folder to write into")
    generation.add_argument("--count", type=int, default=20, help="recordings per gesture")
    generation.add_argument("--rate", type=float, default=50.0, help="sample rate [Hz]")
    generation.add_argument("--seed", type=int, default=0, help="first person's seed")
    generation.set_defaults(handler=_generate)


def _data_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--classes", help="comma-separated gestures (default: every folder)")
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
    """A one-line progress bar on standard error."""

    def __init__(self, title: str, width: int = 30) -> None:
        self.title = title
        self.width = width

    def __call__(self, done: int, total: int, what: str = "") -> None:
        filled = round(self.width * done / max(total, 1))
        bar = "#" * filled + "." * (self.width - filled)
        end = "\n" if done >= total else ""
        print(f"\r{self.title} [{bar}] {done}/{total} {what:<20}", end=end, file=sys.stderr)


def _train(arguments: argparse.Namespace) -> int:
    try:
        examples = load_dataset(arguments.data, _classes(arguments), ProgressBar("reading"))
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
            arguments.data, _classes(arguments) or list(models.labels), ProgressBar("reading")
        )
        report = evaluate(models, examples, ProgressBar("streaming"))
    except HarError as error:
        print(f"tandem har evaluate: {error}", file=sys.stderr)
        return CONFIGURATION_EXIT
    print(json.dumps(report.to_dict(), indent=2) if arguments.json else format_evaluation(report))
    return 0


def _crossval(arguments: argparse.Namespace) -> int:
    try:
        examples = load_dataset(arguments.data, _classes(arguments), ProgressBar("reading"))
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


def _generate(arguments: argparse.Namespace) -> int:
    if arguments.count < 1:
        print("tandem har generate: --count must be at least 1", file=sys.stderr)
        return CONFIGURATION_EXIT
    out = Path(arguments.out)
    try:
        for label in ASSEMBLY_GESTURES:
            (out / label).mkdir(parents=True, exist_ok=True)
            for index in range(arguments.count):
                seed = arguments.seed + index
                recording = generate(label, arguments.rate, seed, person=Person.sample(seed))
                recording.metadata["wearer"] = f"synthetic-{seed}"
                write_native(out / label / f"{label}-{seed:04d}.csv", recording)
    except (ValueError, OSError) as error:
        print(f"tandem har generate: {error}", file=sys.stderr)
        return CONFIGURATION_EXIT
    print(f"wrote {arguments.count} recordings of {', '.join(ASSEMBLY_GESTURES)} to {out}")
    return 0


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
