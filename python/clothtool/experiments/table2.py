"""The paper's Table II protocol (domain notes §5.2, §7.7) on clothtool recordings.

    python -m clothtool.experiments.table2 --train DIR --randomized DIR_PR --out results/

For each representation (dGLI, normalised border, border image): the labelled frames of
the ``--train`` recordings (``clothtool.learn.dataset``), N repetitions (default 30) of a
fresh random 67/33 split, a classifier (default: scikit-learn's random forest with default
settings) fitted on the train part and scored on the test part and on every labelled frame
of the ``--randomized`` recordings (never trained on). Reported: mean ± std accuracy.

Frames of one released interval are near duplicates, so a random frame split puts copies
of a test frame in the training set. The paper's numbers come from such frame splits; the
second table repeats the protocol with splits **by demonstration** (GroupShuffleSplit over
recordings), which measures generalisation to unseen demonstrations.

Outputs in ``--out``: ``table2.md`` (both tables), ``table2.json`` (every repetition's
accuracies, dataset sizes, settings), and ``confusion_<split>_<set>_<repr>.png`` (summed
over repetitions, rows = true label, in the registry's fixed label order; ``<repr>`` is
also ``signatures`` for the signature labeller, which needs no training).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any, Callable, Dict, List, Optional, Sequence

import numpy as np

from clothtool import _clothtool as _native
from clothtool import learn

#: Representations in the paper's column order, with their table titles.
TITLES = {"dgli": "dGLI", "border": "normalised border", "image": "image"}
#: The comparison column: the signature labeller, which needs no training.
SIGNATURES = "signatures"
SIGNATURE_TITLE = "signatures (no training)"
#: Split kinds: random frames (the paper's) and by demonstration.
SPLITS = {"frame": "random 67/33 frame split", "demonstration": "split by demonstration"}


def split_indices(
    y: np.ndarray,
    groups: np.ndarray,
    by: str,
    test_size: float,
    seed: int,
) -> tuple:
    """(train, test) index arrays of one repetition: a stratified random frame split
    (unstratified when a class is too small to stratify), or a GroupShuffleSplit over
    ``groups`` for ``by="demonstration"``."""
    from sklearn.model_selection import GroupShuffleSplit, train_test_split

    idx = np.arange(len(y))
    if by == "frame":
        try:
            return tuple(train_test_split(idx, test_size=test_size, random_state=seed, stratify=y))
        except ValueError:
            return tuple(train_test_split(idx, test_size=test_size, random_state=seed))
    if by == "demonstration":
        gss = GroupShuffleSplit(n_splits=1, test_size=test_size, random_state=seed)
        return next(gss.split(idx, y, groups))
    raise ValueError(f"unknown split {by!r} (expected {', '.join(SPLITS)})")


def run_protocol(
    X: np.ndarray,
    y: np.ndarray,
    groups: np.ndarray,
    X_rand: Optional[np.ndarray],
    y_rand: Optional[np.ndarray],
    *,
    make: Callable[[int], Any],
    label_names: Sequence[str],
    by: str = "frame",
    repetitions: int = 30,
    test_size: float = 0.33,
    seed: int = 0,
    progress: Optional[Callable[[int, float, Optional[float], float], None]] = None,
) -> Dict[str, Any]:
    """Runs the repetitions on one representation. ``make(seed)`` returns a fresh
    unfitted estimator. Returns per-repetition test and randomised-set accuracies and the
    confusion matrices summed over repetitions (label order ``label_names``)."""
    from sklearn.metrics import accuracy_score, confusion_matrix

    names = list(label_names)
    k = len(names)
    out: Dict[str, Any] = {
        "test": [],
        "randomized": [],
        "confusion_test": np.zeros((k, k), dtype=np.int64),
        "confusion_randomized": np.zeros((k, k), dtype=np.int64),
    }
    has_rand = X_rand is not None and y_rand is not None and len(y_rand) > 0
    for rep in range(repetitions):
        t0 = time.perf_counter()
        train, test = split_indices(y, groups, by, test_size, seed + rep)
        model = make(seed + rep)
        model.fit(X[train], y[train])
        pred = model.predict(X[test])
        acc = float(accuracy_score(y[test], pred))
        out["test"].append(acc)
        out["confusion_test"] += confusion_matrix(y[test], pred, labels=names)
        acc_rand = None
        if has_rand:
            pred_r = model.predict(X_rand)
            acc_rand = float(accuracy_score(y_rand, pred_r))
            out["randomized"].append(acc_rand)
            out["confusion_randomized"] += confusion_matrix(y_rand, pred_r, labels=names)
        if progress is not None:
            progress(rep, acc, acc_rand, time.perf_counter() - t0)
    return out


def signature_protocol(
    y: np.ndarray,
    y_sig: np.ndarray,
    groups: np.ndarray,
    y_rand: Optional[np.ndarray],
    y_rand_sig: Optional[np.ndarray],
    *,
    label_names: Sequence[str],
    by: str = "frame",
    repetitions: int = 30,
    test_size: float = 0.33,
    seed: int = 0,
) -> Dict[str, Any]:
    """The signature labeller scored like :func:`run_protocol` (same splits for the same
    seeds): accuracy on each repetition's test part, and on the randomised set (the same
    every repetition, as nothing is trained)."""
    from sklearn.metrics import confusion_matrix

    names = list(label_names)
    k = len(names)
    out: Dict[str, Any] = {
        "test": [],
        "randomized": [],
        "confusion_test": np.zeros((k, k), dtype=np.int64),
        "confusion_randomized": np.zeros((k, k), dtype=np.int64),
    }
    has_rand = y_rand is not None and y_rand_sig is not None and len(y_rand) > 0
    for rep in range(repetitions):
        _, test = split_indices(y, groups, by, test_size, seed + rep)
        out["test"].append(float(np.mean(y_sig[test] == y[test])))
        out["confusion_test"] += confusion_matrix(y[test], y_sig[test], labels=names)
        if has_rand:
            out["randomized"].append(float(np.mean(y_rand_sig == y_rand)))
            out["confusion_randomized"] += confusion_matrix(y_rand, y_rand_sig, labels=names)
    return out


def mean_std(values: Sequence[float]) -> Optional[Dict[str, float]]:
    """Mean and (population) standard deviation, in [0, 1]; None for no values."""
    if len(values) == 0:
        return None
    a = np.asarray(values, dtype=float)
    return {"mean": float(a.mean()), "std": float(a.std())}


def _cell(stat: Optional[Dict[str, float]]) -> str:
    if stat is None:
        return "–"
    return f"{100 * stat['mean']:.1f} ± {100 * stat['std']:.1f} %"


def render_markdown(results: Dict[str, Any]) -> str:
    """The two tables (frame split, by demonstration), rows test split / randomised set,
    one column per representation, plus the dataset sizes."""
    reprs = list(results["representations"])
    titles = dict(TITLES)
    if results["settings"].get("signatures"):
        reprs.append(SIGNATURES)
        titles[SIGNATURES] = SIGNATURE_TITLE
    lines: List[str] = ["# Table II protocol", ""]
    s = results["settings"]
    lines.append(
        f"Classifier `{s['classifier']}`, {s['repetitions']} repetitions, test size "
        f"{s['test_size']:.2f}, seed {s['seed']}."
    )
    lines.append("")
    for by, title in SPLITS.items():
        lines.append(f"## {title}")
        lines.append("")
        lines.append("| | " + " | ".join(titles[r] for r in reprs) + " |")
        lines.append("|---|" + "---|" * len(reprs))
        for row, name in (("test", "test split"), ("randomized", "randomised P&R set")):
            cells = [_cell(results["table"][by][r][row]) for r in reprs]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append("")
    lines.append("## Datasets")
    lines.append("")
    for name, d in results["datasets"].items():
        summ = d["summary"]
        lines.append(
            f"- {name}: {summ['recordings']} recordings, {summ['following']} follow their path, "
            f"{summ['intervals']} intervals, {summ['frames']} labelled frames "
            f"({summ['corrections']} corrections removed); {len(d['excluded'])} excluded"
        )
    lines.append("")
    return "\n".join(lines)


def plot_confusion(matrix: np.ndarray, names: Sequence[str], title: str, path: str) -> None:
    """A confusion matrix as PNG: rows true, columns predicted, in ``names`` order; cells
    show counts, colours the row-normalised rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = len(names)
    rows = matrix.sum(axis=1, keepdims=True)
    rate = np.divide(matrix, rows, out=np.zeros(matrix.shape, dtype=float), where=rows > 0)
    fig, ax = plt.subplots(figsize=(1.0 + 0.7 * k, 1.0 + 0.7 * k))
    ax.imshow(rate, cmap="Blues", vmin=0.0, vmax=1.0)
    ax.set_xticks(range(k))
    ax.set_yticks(range(k))
    ax.set_xticklabels(names, rotation=45, ha="right")
    ax.set_yticklabels(names)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title, fontsize=9)
    for i in range(k):
        for j in range(k):
            if matrix[i, j]:
                ax.text(j, i, str(int(matrix[i, j])), ha="center", va="center",
                        color="white" if rate[i, j] > 0.5 else "black", fontsize=7)
    fig.tight_layout()
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    os.replace(tmp, path)


def parse_args(argv: Optional[Sequence[str]] = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="python -m clothtool.experiments.table2",
        description="Table II protocol: classifiers on dGLI, normalised border and border "
        "image features of labelled clothtool recordings.",
    )
    p.add_argument("--train", nargs="+", required=True, metavar="DIR",
                   help="recordings to train and test on (files or directories)")
    p.add_argument("--randomized", nargs="*", default=[], metavar="DIR",
                   help="randomised position-and-rotation recordings, scored only")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--repetitions", type=int, default=30, help="random splits (default 30)")
    p.add_argument("--test-size", type=float, default=0.33, help="test fraction (default 0.33)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first repetition")
    p.add_argument("--reprs", default="dgli,border,image",
                   help="comma-separated representations (default dgli,border,image)")
    p.add_argument("--splits", default="frame,demonstration",
                   help="comma-separated split kinds (default frame,demonstration)")
    p.add_argument("--classifier", default=learn.DEFAULT_ESTIMATOR,
                   help="dotted path of a scikit-learn classifier class")
    p.add_argument("--classifier-params", default="{}", metavar="JSON",
                   help="constructor arguments of the classifier, as a JSON object")
    p.add_argument("--image-size", type=int, default=64, help="border image side, pixels")
    p.add_argument("--jobs", type=int, default=-1,
                   help="worker threads of a classifier that takes n_jobs (default -1: every "
                   "core; results do not depend on it)")
    p.add_argument("--no-signatures", dest="signatures", action="store_false",
                   help="leave out the signature labeller's column (no training)")
    p.add_argument("--labels", help="label registry file (default: built in)")
    p.add_argument("--grasp-types", help="grasp-type registry file (default: built in)")
    p.add_argument("--graph", help="state graph file (default: built in)")
    args = p.parse_args(argv)
    args.reprs = [r.strip() for r in args.reprs.split(",") if r.strip()]
    for r in args.reprs:
        if r not in TITLES:
            p.error(f"--reprs: unknown representation {r!r} (expected {', '.join(TITLES)})")
    args.splits = [s.strip() for s in args.splits.split(",") if s.strip()]
    for s in args.splits:
        if s not in SPLITS:
            p.error(f"--splits: unknown split {s!r} (expected {', '.join(SPLITS)})")
    if args.repetitions < 1:
        p.error("--repetitions must be at least 1")
    if args.jobs == 0 or args.jobs < -1:
        p.error("--jobs must be -1 (every core) or at least 1")
    if not 0.0 < args.test_size < 1.0:
        p.error("--test-size must be between 0 and 1")
    try:
        args.classifier_params = json.loads(args.classifier_params)
    except json.JSONDecodeError as e:
        p.error(f"--classifier-params: {e}")
    if not isinstance(args.classifier_params, dict):
        p.error("--classifier-params must be a JSON object")
    return args


def _estimator_factory(spec: str, params: Dict[str, Any], jobs: int = -1) -> Callable[[int], Any]:
    """``make(seed)`` for :func:`run_protocol`: a fresh estimator seeded with ``seed`` and,
    when it takes ``n_jobs`` and ``params`` does not set it, running on ``jobs`` threads (a
    random forest's trees are the same for any ``n_jobs``)."""
    probe = learn.make_estimator(spec, **params)  # fails early on a bad --classifier
    names = probe.get_params()
    seeded = "random_state" in names and "random_state" not in params
    threaded = "n_jobs" in names and "n_jobs" not in params

    def make(seed: int) -> Any:
        extra: Dict[str, Any] = {"random_state": seed} if seeded else {}
        if threaded:
            extra["n_jobs"] = jobs
        return learn.make_estimator(spec, **params, **extra)

    return make


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    registry = {"labels": args.labels, "grasp_types": args.grasp_types, "graph": args.graph}
    names = _native.label_names(args.labels)
    make = _estimator_factory(args.classifier, args.classifier_params, args.jobs)
    results: Dict[str, Any] = {
        "settings": {
            "classifier": args.classifier,
            "classifier_params": args.classifier_params,
            "repetitions": args.repetitions,
            "test_size": args.test_size,
            "seed": args.seed,
            "image_size": args.image_size,
            "jobs": args.jobs,
            "train": args.train,
            "randomized": args.randomized,
            "signatures": args.signatures,
        },
        "label_names": names,
        "representations": args.reprs,
        "datasets": {},
        "table": {by: {} for by in SPLITS},
        "runs": {by: {} for by in SPLITS},
    }
    for r in args.reprs:
        info: Dict[str, Any] = {}
        X, y, groups = learn.dataset(args.train, r, image_size=args.image_size, info=info, **registry)
        if len(y) == 0:
            print("error: no labelled frames in --train (see the excluded recordings)", file=sys.stderr)
            for f, why in info["excluded"]:
                print(f"excluded {f}: {why}", file=sys.stderr)
            return 1
        results["datasets"].setdefault("train", {"summary": info["summary"], "excluded": info["excluded"]})
        X_rand = y_rand = None
        if args.randomized:
            info_r: Dict[str, Any] = {}
            X_rand, y_rand, _ = learn.dataset(
                args.randomized, r, image_size=args.image_size, info=info_r, **registry
            )
            results["datasets"].setdefault(
                "randomized", {"summary": info_r["summary"], "excluded": info_r["excluded"]}
            )
        for by in SPLITS:
            if by not in args.splits:
                results["table"][by][r] = {"test": None, "randomized": None}
                continue

            def progress(rep: int, acc: float, acc_r: Optional[float], secs: float,
                         r: str = r, by: str = by) -> None:
                rand = "" if acc_r is None else f", randomised {acc_r:.3f}"
                print(f"[{r}] {by} split {rep + 1}/{args.repetitions}: test {acc:.3f}{rand} "
                      f"({secs:.1f} s)", file=sys.stderr, flush=True)

            run = run_protocol(
                X, y, groups, X_rand, y_rand, make=make, label_names=names, by=by,
                repetitions=args.repetitions, test_size=args.test_size, seed=args.seed,
                progress=progress,
            )
            results["table"][by][r] = {
                "test": mean_std(run["test"]),
                "randomized": mean_std(run["randomized"]),
            }
            results["runs"][by][r] = {
                "test": run["test"],
                "randomized": run["randomized"],
                "confusion_test": run["confusion_test"].tolist(),
                "confusion_randomized": run["confusion_randomized"].tolist(),
            }
            for which in ("test", "randomized"):
                if which == "randomized" and X_rand is None:
                    continue
                plot_confusion(
                    run[f"confusion_{which}"], names,
                    f"{TITLES[r]}, {SPLITS[by]}, {which} (sum of {args.repetitions})",
                    os.path.join(args.out, f"confusion_{by}_{which}_{r}.png"),
                )
    if args.signatures:
        y, y_sig, groups = learn.signature_labels(args.train, **registry)
        y_rand = y_rand_sig = None
        if args.randomized:
            y_rand, y_rand_sig, _ = learn.signature_labels(args.randomized, **registry)
        for by in SPLITS:
            if by not in args.splits:
                results["table"][by][SIGNATURES] = {"test": None, "randomized": None}
                continue
            run = signature_protocol(
                y, y_sig, groups, y_rand, y_rand_sig, label_names=names, by=by,
                repetitions=args.repetitions, test_size=args.test_size, seed=args.seed,
            )
            results["table"][by][SIGNATURES] = {
                "test": mean_std(run["test"]),
                "randomized": mean_std(run["randomized"]),
            }
            results["runs"][by][SIGNATURES] = {
                k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in run.items()
            }
            print(f"[{SIGNATURES}] {by} split: test {np.mean(run['test']):.3f}", file=sys.stderr)
            for which in ("test", "randomized"):
                if which == "randomized" and y_rand is None:
                    continue
                plot_confusion(
                    run[f"confusion_{which}"], names,
                    f"{SIGNATURE_TITLE}, {SPLITS[by]}, {which} (sum of {args.repetitions})",
                    os.path.join(args.out, f"confusion_{by}_{which}_{SIGNATURES}.png"),
                )
    md = render_markdown(results)
    learn._write_atomically(os.path.join(args.out, "table2.md"), md)
    learn._write_atomically(os.path.join(args.out, "table2.json"), json.dumps(results, indent=1) + "\n")
    sys.stdout.write(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
