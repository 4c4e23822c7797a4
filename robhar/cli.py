"""The ``robhar`` command line.

Subcommands: ``robhar data stats``, ``robhar data plot``, ``robhar train``,
``robhar evaluate``, ``robhar predict``. Every subcommand has
``--help`` with an example; figures go to stdout, as JSON with ``--json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

__all__ = ["main"]


def _percentiles(n: np.ndarray) -> dict:
    if len(n) == 0:
        return {"min": None, "mean": None, "max": None, "p1": None, "p50": None, "p99": None}
    p1, p5, p50, p95, p99 = np.percentile(n, [1, 5, 50, 95, 99])
    return {"min": int(n.min()), "mean": float(n.mean()), "max": int(n.max()), "p1": float(p1),
            "p5": float(p5), "p50": float(p50), "p95": float(p95), "p99": float(p99)}


def data_stats(root=None, *, window_s: float = 2.0, stride_frames: int = 10,
               near_field_m: float | None = None) -> dict:
    """Recordings, frames, duration, points per frame and windows per split and class."""
    from .data import MMACTIVITY_CLASSES, MMActivity, make_windows

    ds = MMActivity(root, near_field_m=near_field_m, frame="ros")
    out: dict = {"root": str(ds.root), "window_s": window_s, "stride_frames": stride_frames,
                 "near_field_m": near_field_m, "per_split_class": {}, "per_split": {}}
    for split in ("Train", "Test"):
        split_n = []
        split_tot = {"files": 0, "frames": 0, "points": 0, "duration_s": 0.0, "windows": 0}
        for c in MMACTIVITY_CLASSES:
            n_all, tot = [], {"files": 0, "frames": 0, "points": 0, "duration_s": 0.0, "windows": 0}
            for path in ds.recordings(split, [c]):
                seq = ds.load(path)
                n = seq.n_points
                n_all.append(n)
                tot["files"] += 1
                tot["frames"] += seq.n_frames
                tot["points"] += int(n.sum())
                tot["duration_s"] += seq.duration_s
                tot["windows"] += len(make_windows(seq, window_s, stride_frames=stride_frames))
            n_all = np.concatenate(n_all) if n_all else np.zeros(0, int)
            tot["points_per_frame"] = _percentiles(n_all)
            out["per_split_class"][f"{split}/{c}"] = tot
            split_n.append(n_all)
            for k in split_tot:
                split_tot[k] += tot[k]
        split_tot["points_per_frame"] = _percentiles(np.concatenate(split_n))
        out["per_split"][split] = split_tot
    out["removed_points"] = ds.removed_points
    return out


def cmd_data_stats(args) -> int:
    stats = data_stats(args.root, window_s=args.window, stride_frames=args.stride_frames,
                       near_field_m=args.near_field)
    if args.json:
        print(json.dumps(stats, indent=1))
        return 0
    print(f"MMActivity at {stats['root']}  (windows: {args.window} s, stride {args.stride_frames} frames"
          + (f"; points closer than {args.near_field} m dropped" if args.near_field else "") + ")")
    print(f"  {'split/class':14s} {'files':>5s} {'frames':>7s} {'dur_s':>7s} {'windows':>7s}"
          f" {'pts/frame min':>13s} {'mean':>6s} {'max':>4s} {'p1':>5s} {'p99':>5s}")
    rows = list(stats["per_split_class"].items()) + [(k + "/all", v) for k, v in stats["per_split"].items()]
    for key, t in rows:
        p = t["points_per_frame"]
        print(f"  {key:14s} {t['files']:5d} {t['frames']:7d} {t['duration_s']:7.1f} {t['windows']:7d}"
              f" {p['min']:13d} {p['mean']:6.1f} {p['max']:4d} {p['p1']:5.1f} {p['p99']:5.1f}")
    if stats["removed_points"]:
        print(f"  near-field points removed: {stats['removed_points']}")
    return 0


def cmd_data_plot(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .data import PointCloudSequence

    seq = PointCloudSequence.load(args.seq)
    n = seq.n_points
    k = min(args.frames, max(seq.n_frames, 1))
    picks = np.linspace(0, seq.n_frames - 1, k).round().astype(int) if seq.n_frames else []
    fig = plt.figure(figsize=(4 * k + 1, 8))
    lim = (np.percentile(seq.points[:, :3], [1, 99], axis=0) if len(seq.points)
           else np.array([[-1, 0, -1], [1, 2, 1]]))
    has_v = "velocity" in seq.point_features
    vcol = seq.point_features.index("velocity") if has_v else None
    vmax = float(np.abs(seq.points[:, vcol]).max()) if has_v and len(seq.points) else 1.0
    sc = None
    for i, f in enumerate(picks):
        ax = fig.add_subplot(2, k, i + 1, projection="3d")
        p = seq.frame(int(f))
        c = p[:, vcol] if has_v else "C0"
        sc = ax.scatter(p[:, 0], p[:, 1], p[:, 2], c=c, cmap="coolwarm", s=14,
                        vmin=-vmax or -1, vmax=vmax or 1)
        for j, name in enumerate("xyz"):
            getattr(ax, f"set_{name}lim")(lim[0, j], lim[1, j])
            getattr(ax, f"set_{name}label")(f"{name} (m)")
        t = seq.frame_t[f] - seq.frame_t[0]
        ax.set_title(f"frame {f} (t = {t:.2f} s, {len(p)} points)", fontsize=9)
    if has_v and sc is not None:
        cax = fig.add_axes([0.93, 0.58, 0.012, 0.3])
        fig.colorbar(sc, cax=cax, label="velocity (m/s)")
    ax = fig.add_subplot(2, 1, 2)
    ax.plot(seq.frame_t - seq.frame_t[0], n, lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("points per frame")
    title = Path(args.seq).name + (f"  [{seq.label}]" if seq.label else "")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.subplots_adjust(left=0.05, right=0.91, hspace=0.25)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")
    return 0


def cmd_train(args) -> int:
    from .train import load_recipe, train

    over = {}
    if args.model:
        over["model.name"] = args.model
    if args.epochs:
        over["train.epochs"] = args.epochs
    if args.root:
        over["data.root"] = args.root
    recipe = load_recipe(args.config, **over)
    out = Path(args.out or f"runs/{recipe['model']['name']}")
    rep = train(recipe, out, resume=args.resume)
    from .distributed import shutdown, world

    lead = world()[0] == 0
    shutdown()
    if lead:
        print(f"best validation macro-F1 {rep.get('macro_f1', float('nan')):.2f}; weights {out / 'best.pt'}")
    return 0


def cmd_evaluate(args) -> int:
    from .evaluate import evaluate
    from .metrics import plot_confusion

    if args.continuous:
        from .evaluate import continuous_sequences, evaluate_continuous

        seqs = continuous_sequences(args.weights, args.data, args.split, n=args.continuous)
        rep = evaluate_continuous(args.weights, seqs)
        rows = ["none", "hmm", "ctc", "hmm-ctc"]
        if args.ctc_head:
            from .transition.ctc_train import evaluate_ctc_head

            rep["ctc-head"] = evaluate_ctc_head(args.ctc_head, seqs)
            rows.append("ctc-head")
        if args.json:
            Path(args.json).parent.mkdir(parents=True, exist_ok=True)
            Path(args.json).write_text(json.dumps(rep, indent=1))
        print(f"{rep['sequences']} continuous sequences")
        print("smoothing  frame-acc  frame-macroF1  edit   F1@10  F1@25  F1@50  segments/true")
        for k in rows:
            r = rep[k]
            print(f"{k:9s}  {r['frame_accuracy']:8.2f}  {r['frame_macro_f1']:13.2f}  {r['edit']:5.1f}  "
                  f"{r['f1@10']:5.1f}  {r['f1@25']:5.1f}  {r['f1@50']:5.1f}  {r['over_segmentation']:6.2f}")
        return 0
    rep = evaluate(args.weights, args.data, args.split, stride_frames=args.stride_frames)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(rep, indent=1))
    if args.confusion:
        plot_confusion(rep, args.confusion, title=f"{rep['model']} on {args.split}: macro F1 {rep['macro_f1']:.2f}")
    print(f"{rep['model']} ({rep['n_parameters']} parameters) on {rep['split']}, {rep['windows']} windows: "
          f"accuracy {rep['micro_accuracy']:.2f}, macro P {rep['macro_precision']:.2f}, R {rep['macro_recall']:.2f}, "
          f"F1 {rep['macro_f1']:.2f} (mean per-class F1 {rep['mean_class_f1']:.2f})")
    return 0


def cmd_predict(args) -> int:
    from .data import PointCloudSequence
    from .evaluate import label_sequence

    seq = PointCloudSequence.load(args.seq)
    r = label_sequence(seq, args.weights, smooth=args.smooth, window_s=args.window, stride_s=args.stride,
                       threshold=args.threshold, min_steps=args.min_steps)
    probs, classes = r["frame_probs"], r["classes"]
    labels = np.array(classes)[probs.argmax(1)] if args.smooth == "none" else r["frame_labels"]
    t = seq.frame_t - seq.frame_t[0]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w") as f:
        f.write("frame,time_s,label," + ",".join(f"p_{c}" for c in classes) + "\n")
        for i, p in enumerate(probs):
            f.write(f"{i},{t[i]:.4f},{labels[i]}," + ",".join(f"{v:.5f}" for v in p) + "\n")
    names, counts = np.unique(labels, return_counts=True)
    print(f"wrote {out}: {len(probs)} frames, smoothing {args.smooth}; "
          + ", ".join(f"{a} {b}" for a, b in zip(names, counts)))
    return 0


def cmd_fit_hmm(args) -> int:
    from .evaluate import resolve_weights
    from .transition.fit import fit_hmm, save_hmm

    hmm = fit_hmm(args.weights, args.data, emission_weight=args.emission_weight, emission=args.emission)
    w = resolve_weights(args.weights)
    if args.out:
        out = Path(args.out)
        out.write_text(json.dumps(hmm.to_dict(), indent=1))
    else:
        out = save_hmm(hmm, w)
    A = np.exp(hmm.log_trans)
    print(f"wrote {out}; stay probabilities per {hmm.step_s:.2f} s step: "
          + ", ".join(f"{c} {A[i, i]:.3f}" for i, c in enumerate(hmm.classes)))
    return 0


def cmd_stream(args) -> int:
    from .stream import StreamRecognizer, _mounting, open_source, run_stream

    rec = StreamRecognizer(args.weights, smooth=args.smooth, lag=args.lag, threshold=args.threshold,
                           min_steps=args.min_steps)
    mount = _mounting(args.mounting)

    def echo(ev):
        if ev["type"] == "activity":
            print(f"{ev['t']:8.2f} s  {ev['label']}")
        elif ev["type"] == "fall_alert":
            print(f"{ev['t']:8.2f} s  FALL ALERT (confidence {ev['confidence']:.2f}, raised at {ev['decided_at']:.2f} s)")

    frames = open_source(args.source, cfg=args.cfg, mounting=mount, realtime=args.realtime, seed=args.seed,
                         cli_port=args.cli_port, idle_s=args.idle_timeout, raw_log=args.raw_log)
    summary = run_stream(rec, frames, out=args.out, echo=echo, max_frames=args.max_frames)
    lat = summary["latency_ms"]
    if lat["windows"]:
        print(f"{lat['windows']} windows; latency per window p50 {lat['p50']:.1f} ms, p99 {lat['p99']:.1f} ms "
              f"(stride {1e3 * summary['stride_s']:.0f} ms)")
    return 0


def cmd_export(args) -> int:
    from .export import export_model

    rep = export_model(args.weights, args.format, args.out)
    diff = rep["max_abs_diff"]
    print(f"wrote {rep['file']} ({rep['format']}); " + (f"largest output difference {diff:.2e}" if diff is not None
                                                         else rep.get("note", "")))
    if diff is not None and diff > 1e-4:
        print("robhar: error: the exported model disagrees with the original", file=sys.stderr)
        return 2
    return 0


def cmd_simulate_dataset(args) -> int:
    from .simulate import MMACTIVITY_ACTIVITIES, PAPER_ACTIVITIES, simulate_dataset

    acts = PAPER_ACTIVITIES if args.activities in (None, "paper") else (
        MMACTIVITY_ACTIVITIES if args.activities == "mmactivity" else tuple(a.strip() for a in args.activities.split(",")))
    n_cont = args.continuous if args.continuous is not None else 0
    meta = simulate_dataset(args.cfg, args.out, scenes=args.scenes, activities=acts, continuous=n_cont,
                            seed=args.seed, workers=args.workers, clutter=args.clutter, keep_cubes=args.keep_cubes)
    print(f"wrote {meta['recordings']} recordings, {meta['frames']} frames, to {args.out}")
    return 0


def cmd_train_ctc(args) -> int:
    from .evaluate import resolve_weights
    from .train import load_checkpoint
    from .transition.ctc_train import train_ctc_head
    from .transition.fit import training_label_sequences

    _, meta = load_checkpoint(resolve_weights(args.weights))
    seqs = training_label_sequences(meta, args.data, n_continuous=args.sequences, joined=True)
    r = train_ctc_head(args.weights, seqs, args.out, crop_s=args.crop, epochs=args.epochs, steps=args.steps,
                       lr=args.lr, seed=args.seed)
    print(f"wrote {r['file']}; final CTC loss {r['history'][-1]['ctc_loss']:.3f}")
    return 0


def cmd_demo(args) -> int:
    from .demo import run_demo

    run_demo(args.out, weights=args.weights, script=args.script, cfg=args.cfg, seed=args.seed, smooth=args.smooth)
    return 0


def _smoothing_args(p, default: str) -> None:
    p.add_argument("--smooth", default=default, choices=["none", "hmm", "ctc", "hmm-ctc"],
                   help=f"transition smoothing of the window decisions (default {default}; the HMM ones use "
                        "the HMM shipped beside the weights, see fit-hmm)")
    p.add_argument("--threshold", type=float, default=0.6,
                   help="CTC blank: windows whose top posterior is below this count as blank (default 0.6)")
    p.add_argument("--min-steps", type=int, default=3,
                   help="shortest activity run kept, in windows; online, the windows that confirm a new "
                        "activity (default 3)")


def build_parser() -> argparse.ArgumentParser:
    fmt = argparse.RawDescriptionHelpFormatter
    p = argparse.ArgumentParser(
        prog="robhar", formatter_class=fmt,
        description="RobHAR: human-activity recognition from mmWave point clouds.",
        epilog="examples:\n  robhar data stats\n  robhar data plot rec.npz --out fig.png\n"
               "  robhar train --config cfg/train/mmactivity.toml --out runs/lpn\n"
               "  robhar evaluate --weights mmactivity --split Test\n"
               "  robhar predict rec.npz --weights mmactivity --out pred.csv\n"
               "  robhar simulate-dataset --cfg cfg/radar/robhar_3x4.cfg --scenes 40 --out sim/train\n\n"
               "run 'robhar COMMAND --help' for each command.")
    from . import __version__

    p.add_argument("--version", action="version", version=f"robhar {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    data = sub.add_parser("data", formatter_class=fmt, help="point-cloud datasets",
                          description="Inspect point-cloud datasets and sequence files.",
                          epilog="examples:\n  robhar data stats --json\n"
                                 "  robhar data plot rec.npz --out fig.png")
    dsub = data.add_subparsers(dest="data_command", metavar="SUBCOMMAND")
    st = dsub.add_parser(
        "stats", formatter_class=fmt, help="recordings, frames, points per frame, windows",
        description="Statistics of the MMActivity copy per split and class.",
        epilog="examples:\n  robhar data stats\n  robhar data stats --window 3 --stride-frames 10 --json\n"
               "  robhar data stats --root /data/mmactivity --near-field 0.2")
    st.add_argument("--root", help="MMActivity root (default $ROBHAR_SHARED/data/mmactivity)")
    st.add_argument("--window", type=float, default=2.0, help="window length in seconds (default 2)")
    st.add_argument("--stride-frames", type=int, default=10, help="window stride in frames (default 10)")
    st.add_argument("--near-field", type=float, default=None,
                    help="drop points closer than this many metres first (default: keep all)")
    st.add_argument("--json", action="store_true", help="machine-readable output")
    st.set_defaults(func=cmd_data_stats)
    pl = dsub.add_parser(
        "plot", formatter_class=fmt, help="a few frames in 3-D and points per frame",
        description="Plot a point-cloud sequence file: some frames in 3-D (coloured by "
                    "velocity) and the number of points per frame over time.",
        epilog="examples:\n  robhar data plot ../shared/data/mmactivity/Train/walk/20_walk_1.npz "
               "--out walk.png")
    pl.add_argument("seq", help="point-cloud sequence .npz")
    pl.add_argument("--out", required=True, help="output PNG")
    pl.add_argument("--frames", type=int, default=4, help="frames to draw in 3-D (default 4)")
    pl.set_defaults(func=cmd_data_plot)

    tr = sub.add_parser(
        "train", formatter_class=fmt, help="train a model from a TOML recipe",
        description="Train on MMActivity's Train split (validation: whole recordings held out) into a "
                    "resumable run directory: config.json, metrics.jsonl, best.pt, last.pt.",
        epilog="examples:\n  robhar train --config cfg/train/mmactivity.toml --out runs/lpn\n"
               "  robhar train --config cfg/train/mmactivity.toml --model lpn-gru --epochs 20 --out runs/gru\n"
               "  robhar train --config cfg/train/mmactivity.toml --out runs/lpn --resume\n"
               "  # data-parallel, 2 processes on this machine (gloo on CPU, nccl on GPUs); the same\n"
               "  # result as one process for the same global batch_size:\n"
               "  torchrun --standalone --nproc_per_node 2 -m robhar.cli train --config cfg/train/mmactivity.toml")
    tr.add_argument("--config", default=None, help="TOML recipe (default: the built-in one)")
    tr.add_argument("--model", help="lpn-bililstm, lpn-gru, td-cnn-bilstm or td-cnn-mlp")
    tr.add_argument("--out", help="run directory (default runs/MODEL)")
    tr.add_argument("--epochs", type=int, help="override the recipe's epochs")
    tr.add_argument("--root", help="MMActivity root (default $ROBHAR_SHARED/data/mmactivity)")
    tr.add_argument("--resume", action="store_true", help="continue from RUN/last.pt")
    tr.set_defaults(func=cmd_train)

    ev = sub.add_parser(
        "evaluate", formatter_class=fmt, help="classification report on an MMActivity split or a simulated set",
        description="Micro accuracy, macro precision, recall and F1 (the paper's definitions) and the "
                    "confusion matrix of a checkpoint on a split (a simulation model: on a simulated dataset's "
                    "discrete recordings); with --continuous, frame and segment figures of every smoother.",
        epilog="examples:\n  robhar evaluate --weights runs/lpn/best.pt --split Test --json out/test.json "
               "--confusion out/test.png\n"
               "  robhar evaluate --weights sim --data sim/test\n"
               "  robhar evaluate --weights mmactivity --continuous 30\n"
               "  robhar evaluate --weights sim --data sim/test --continuous")
    ev.add_argument("--weights", required=True, help="checkpoint (best.pt) or a shipped model name")
    ev.add_argument("--data", default=None,
                    help="MMActivity root (default $ROBHAR_SHARED/data/mmactivity) or a simulated dataset")
    ev.add_argument("--split", default="Test", choices=["Train", "Test"])
    ev.add_argument("--stride-frames", type=int, default=None,
                    help="window stride in frames (default: the model's training stride)")
    ev.add_argument("--continuous", type=int, nargs="?", const=30, default=None,
                    help="continuous recognition instead: every smoother on N sequences joined from the split's "
                         "recordings (MMActivity; default 30) or a simulated dataset's continuous/ ones")
    ev.add_argument("--ctc-head", default=None,
                    help="with --continuous: also a CTC-trained frame head (robhar train-ctc), as 'ctc-head'")
    ev.add_argument("--json", help="write the report here")
    ev.add_argument("--confusion", help="write the confusion matrix PNG here")
    ev.set_defaults(func=cmd_evaluate)

    pr = sub.add_parser(
        "predict", formatter_class=fmt, help="per-frame activity labels for a sequence file",
        description="Slide windows over a point-cloud sequence (.npz from mmwave process or mmwave "
                    "stream), classify each and give every frame the mean probabilities of its windows.",
        epilog="examples:\n  robhar predict rec.npz --weights runs/lpn/best.pt --out pred.csv\n"
               "  robhar predict rec.npz --weights runs/lpn/best.pt --stride 0.1 --out pred.csv")
    pr.add_argument("seq", help="point-cloud sequence .npz")
    pr.add_argument("--weights", required=True, help="checkpoint or shipped model name")
    pr.add_argument("--window", type=float, default=None, help="window in seconds (default: the model's)")
    pr.add_argument("--stride", type=float, default=None, help="stride in seconds (default: the model's)")
    pr.add_argument("--out", required=True, help="CSV: frame,time_s,label,p_<class>...")
    _smoothing_args(pr, "none")
    pr.set_defaults(func=cmd_predict)

    fh = sub.add_parser(
        "fit-hmm", formatter_class=fmt, help="estimate the HMM of a trained model from its training data",
        description="Count start and transition probabilities (with smoothing and a self-transition prior "
                    "at the model's window stride) and the confusion emissions in the model's training data "
                    "(a simulated dataset, or continuous sequences joined from MMActivity's Train split); "
                    "writes NAME_hmm.json beside NAME.pt, where --smooth hmm|hmm-ctc finds it.",
        epilog="examples:\n  robhar fit-hmm --weights runs/sim/best.pt --data sim/train\n"
               "  robhar fit-hmm --weights runs/lpn/best.pt")
    fh.add_argument("--weights", required=True, help="checkpoint or shipped model name")
    fh.add_argument("--data", default=None, help="training data (default: the recipe's root)")
    fh.add_argument("--emission", default="hybrid", choices=["hybrid", "confusion"],
                    help="emissions: the posteriors over the class prior (hybrid, default) or the confusion "
                         "matrix of the model on its training data")
    fh.add_argument("--emission-weight", type=float, default=1.0, help="weight of the classifier's scores")
    fh.add_argument("--out", default=None, help="output NAME_hmm.json (default: beside the weights)")
    fh.set_defaults(func=cmd_fit_hmm)
    sm = sub.add_parser(
        "stream", formatter_class=fmt, help="real-time recognition with fall alerts",
        description="Frames from a source -> sliding windows -> model -> online smoother -> events: activity "
                    "changes and fall alerts printed live, every event written as a JSON line (--out), the "
                    "latency per window measured. Sources: uart:PORT (SDK demo points), capture:FILE.bin "
                    "(DCA1000 raw, needs --cfg), replay:SEQ.npz, sim:SCRIPT (simulated person, needs --cfg).",
        epilog="examples:\n  robhar stream --source sim:walking:4,falling:1.1,lying:4,rising:3,standing:3 "
               "--cfg cfg/radar/robhar_3x4.cfg --weights sim --out events.jsonl\n"
               "  robhar stream --source replay:rec.npz --weights mmactivity --smooth none\n"
               "  robhar stream --source capture:adc.bin --cfg cfg/radar/robhar_3x4.cfg --mounting robhar "
               "--weights sim\n"
               "  robhar stream --source uart:/dev/ttyACM1 --cli-port /dev/ttyACM0 --cfg my.cfg --mounting 1.6,20 "
               "--weights sim")
    sm.add_argument("--source", required=True, help="uart:PORT | capture:FILE | replay:SEQ.npz | sim:SCRIPT")
    sm.add_argument("--weights", required=True, help="checkpoint or shipped model name")
    _smoothing_args(sm, "hmm-ctc")
    sm.add_argument("--lag", type=int, default=20,
                    help="online Viterbi: decide at the latest this many windows late (default 20; decisions come "
                         "when the survivor paths merge, typically 1 to 2 windows late)")
    sm.add_argument("--cfg", default=None, help="radar .cfg (capture: and sim: sources; uart: frame period)")
    sm.add_argument("--cli-port", default=None, help="uart: the CLI port; sends --cfg and starts the radar first")
    sm.add_argument("--mounting", default=None,
                    help="radar points to the floor frame: 'robhar' (1.6 m, 20 deg) or 'HEIGHT,PITCH'")
    sm.add_argument("--raw-log", default=None, help="uart: append every byte received to this file")
    sm.add_argument("--idle-timeout", type=float, default=5.0,
                    help="uart: stop when no byte has arrived for this many seconds (default 5)")
    sm.add_argument("--realtime", action="store_true", help="replay: pace frames at their recorded times")
    sm.add_argument("--max-frames", type=int, default=None, help="stop after N frames")
    sm.add_argument("--seed", type=int, default=0, help="sim: seed")
    sm.add_argument("--out", default=None, help="events as JSON lines")
    sm.set_defaults(func=cmd_stream)
    tc = sub.add_parser(
        "train-ctc", formatter_class=fmt, help="train a frame-level head with CTC on continuous sequences",
        description="The CTC route for whole sequences: the trained window model's LPN and BiLiteLSTM with a "
                    "per-frame head of classes + blank, trained with torch.nn.CTCLoss on random crops of the "
                    "training data's continuous sequences (a simulated dataset's, or ones joined from "
                    "MMActivity's Train split). Evaluate with `robhar evaluate --continuous --ctc-head FILE`.",
        epilog="examples:\n  robhar train-ctc --weights sim --data sim/train --out runs/sim_ctc.pt\n"
               "  robhar train-ctc --weights mmactivity --sequences 200 --out runs/mma_ctc.pt")
    tc.add_argument("--weights", required=True, help="the window model to start from")
    tc.add_argument("--data", default=None, help="training data (default: the model's recipe root)")
    tc.add_argument("--out", required=True, help="output checkpoint")
    tc.add_argument("--crop", type=float, default=6.0, help="crop length in seconds (default 6)")
    tc.add_argument("--epochs", type=int, default=15)
    tc.add_argument("--steps", type=int, default=60, help="batches per epoch (default 60)")
    tc.add_argument("--sequences", type=int, default=200,
                    help="continuous sequences to join from the training recordings (default 200)")
    tc.add_argument("--lr", type=float, default=1e-3, help="AdamW learning rate (default 1e-3)")
    tc.add_argument("--seed", type=int, default=0)
    tc.set_defaults(func=cmd_train_ctc)
    from .demo import DEMO_SCRIPT

    dm = sub.add_parser(
        "demo", formatter_class=fmt, help="the continuous-recognition demo on a simulated scene",
        description="A simulated person walks, falls, lies, rises and stands in front of the paper's radar: "
                    "IF samples -> chain -> model -> HMM-CTC, in stream mode; prints the timeline and the "
                    "fall alert, writes OUT/timeline.png and OUT/report.json. Needs nothing but the package.",
        epilog="examples:\n  robhar demo\n  robhar demo --out demo_out --smooth hmm\n"
               "  robhar demo --script walking:3,standing:2,falling:1,lying:4 --seed 7")
    dm.add_argument("--out", default="demo_out", help="output folder (default demo_out)")
    dm.add_argument("--weights", default="sim", help="model (default: the shipped simulation model)")
    dm.add_argument("--script", default=DEMO_SCRIPT, help=f"ACTIVITY:SECONDS,... (default {DEMO_SCRIPT})")
    dm.add_argument("--cfg", default=None, help="radar .cfg (default: the one the model was trained with)")
    dm.add_argument("--smooth", default="hmm-ctc", choices=["none", "hmm", "ctc", "hmm-ctc"])
    dm.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    dm.set_defaults(func=cmd_demo)
    sd = sub.add_parser(
        "simulate-dataset", formatter_class=fmt, help="simulated people -> labelled point-cloud sequences",
        description="Scripted people (articulated bodies of point scatterers) in a room, seen by the "
                    "radar of CFG mounted 1.6 m high with 20 degrees pitch: IF samples through the chain "
                    "into point-cloud sequences in the floor frame with per-frame labels. Discrete "
                    "recordings go to OUT/discrete/<activity>/, continuous ones to OUT/continuous/.",
        epilog="examples:\n  robhar simulate-dataset --cfg cfg/radar/robhar_3x4.cfg --scenes 40 --out sim/train\n"
               "  robhar simulate-dataset --cfg cfg/radar/robhar_3x4.cfg --scenes 20 --seed 1 --out sim/test\n"
               "  robhar simulate-dataset --cfg cfg/radar/robhar_3x4.cfg --scenes 0 --continuous 10 --out sim/cont\n"
               "  robhar simulate-dataset --cfg cfg/radar/robhar_3x4.cfg --scenes 5 --activities mmactivity "
               "--out sim/mma")
    sd.add_argument("--cfg", required=True, help="TI mmWave SDK .cfg (with a board)")
    sd.add_argument("--scenes", type=int, default=20, help="discrete recordings per activity (default 20)")
    sd.add_argument("--out", required=True, help="dataset directory")
    sd.add_argument("--activities", default=None,
                    help="'paper' (walking,falling,standing,rising,lying; default), 'mmactivity' "
                         "(boxing,jacks,jump,squats,walking) or a comma-separated list")
    sd.add_argument("--continuous", type=int, nargs="?", const=10, default=None,
                    help="also make N continuous recordings of chained activities (default 10 when given)")
    sd.add_argument("--seed", type=int, default=0, help="dataset seed (default 0)")
    sd.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    sd.add_argument("--clutter", type=int, default=8, help="up to N static room scatterers (default 8)")
    sd.add_argument("--keep-cubes", action="store_true", help="also keep every raw cube as a DCA1000 .bin")
    sd.set_defaults(func=cmd_simulate_dataset)
    ex = sub.add_parser(
        "export", formatter_class=fmt, help="export a model to TorchScript or ONNX",
        description="Trace the model to TorchScript or export it to ONNX, then check that the "
                    "exported model gives the same outputs.",
        epilog="examples:\n  robhar export --weights runs/lpn/best.pt --format torchscript --out lpn.ts\n"
               "  robhar export --weights runs/lpn/best.pt --format onnx --out lpn.onnx")
    ex.add_argument("--weights", required=True, help="checkpoint or shipped model name")
    ex.add_argument("--format", required=True, choices=["torchscript", "onnx"])
    ex.add_argument("--out", required=True, help="output file")
    ex.set_defaults(func=cmd_export)
    return p


def main(argv=None) -> int:
    from .data.sequence import SequenceError

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        (parser if not getattr(args, "command", None) else
         parser._subparsers._group_actions[0].choices[args.command]).print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except (SequenceError, ValueError, FileNotFoundError) as exc:
        print(f"robhar: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
