"""`atcrf anticipate LOG`: anticipation of one session MCAP with a model a workspace has fitted.

LOG is any session MCAP (`atcrf convert` writes them), also one of a session that is in no fold,
such as a converted robot log. The model is a fold's `fit` output: by default the fold whose test
subject is the session's (its model never saw that subject), else the model of every labelled
subject (an evaluation-only fold such as fold-robot); `--fold` picks one. The session is brought
to the model's rate first, as the anticipate step does; frame positions count its frames there.

Without --at: anticipations every `every_s` of observed time (the workspace's [steps.anticipate]
parameters), written with the session as `/anticipation` into an annotated MCAP
(stages.export.annotate.write_annotated_mcap: the annotate step's format, so `atcrf replay` and
Foxglove show it). With --at F: one anticipation at position F, its top-3 per horizon printed.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pipeline.commands import options
from pipeline.commands.options import at_least, positive
from stages.errors import InputError, UsageError

ONLINE_SEGMENTING = ("full", "full_no_types")  # the methods that segment the observed past with the DP

if TYPE_CHECKING:
    from pipeline.engine.step import Fold
    from pipeline.workspace import Workspace
    from stages.anticipation.hypotheses import Anticipation
    from stages.segmentation.candidates import SegmentationParams
    from stages.session import Session

DEFAULT_METHOD = "atcrf_discrete"
SEGMENTATIONS = ("ground_truth", "heuristic")  # stages.anticipation.observe.SEGMENTATIONS (kept light for --help)
TOP_K = 3


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "anticipate",
        help="anticipate a session MCAP with a fitted model: /anticipation into an MCAP, or the top-3 at a frame",
        description="Anticipate what happens next in one session MCAP (any session, also a converted robot "
        "log in no fold) with a model the workspace has fitted: the session's messages plus /anticipation "
        "(one message per anticipation point and horizon) into --out, or with --at FRAME the top-3 futures "
        "at that frame.",
    )
    options.add_data_input(p, "LOG", "a session MCAP (atcrf convert writes them)", "a session MCAP (.mcap)")
    options.add_workspace(p)
    options.add_out(
        p,
        "the session MCAP with /anticipation (required unless --at is given)",
        folder=False,
        required=False,
    )
    p.add_argument(
        "--method",
        default=DEFAULT_METHOD,
        metavar="M",
        help=f"the anticipation method (default {DEFAULT_METHOD}; chance, nn_exemplar, co_occurrence, markov, "
        "atcrf_discrete, atcrf, full, full_no_types)",
    )
    p.add_argument(
        "--fold",
        metavar="N",
        help="the fold whose fitted model to use: its number (3, robot) or name (fold-Subject3) (default: the "
        "fold that holds out the session's subject, else the model of every labelled subject)",
    )
    p.add_argument(
        "--at",
        type=at_least(int, 0),
        metavar="FRAME",
        help="anticipate once, having observed frames 0..FRAME, and print the top-3 per horizon; FRAME is a "
        "0-based position over the session at the model's rate (14 Hz: FRAME / 14 s after the first frame)",
    )
    p.add_argument(
        "--horizon",
        type=positive(float),
        nargs="+",
        metavar="S",
        help="horizons in seconds (default: the workspace's [steps.anticipate] horizons_s, 1 3 10)",
    )
    p.add_argument(
        "--segmentation",
        choices=SEGMENTATIONS,
        help="how the observed past is segmented (default: ground_truth when the session is labelled, else heuristic)",
    )
    options.add_json(p)
    p.set_defaults(func=run)


# --------------------------------------------------------------------------------------------
# The model


@dataclass(frozen=True)
class ChosenModel:
    fold: Fold
    folder: Path
    why: str


def choose_model(ws: Workspace, subject: str, fold_spec: str | None) -> ChosenModel:
    """The fitted model to anticipate a session of `subject` with (module docstring); UsageError
    when that fold is not fitted or none fits the description."""
    from pipeline import workflow

    graph = workflow.build_graph(ws, until="fit")
    folds = [inst.fold for inst in graph.of_step("fit") if inst.fold is not None]
    if not folds:
        raise UsageError(f"{ws.root} has no fold (it needs sessions of a known subject to train a model on)")
    names = ", ".join(f.name for f in folds)
    if fold_spec is not None:
        fold = next((f for f in folds if fold_spec in (f.name, f.number, f.test_subject)), None)
        if fold is None:
            raise UsageError(f"--fold {fold_spec}: {ws.root} has no such fold (expected one of {names})")
        why = "chosen with --fold"
    else:
        training = {s.session_id for s in graph.sessions if s.subject and not s.evaluation_only}
        own = next((f for f in folds if f.test_subject == subject), None)
        every = next((f for f in folds if training and set(f.train) == training), None)
        if own is not None:
            fold, why = own, f"its test subject is the session's ({subject}): trained without it"
            if own is every:
                why += ", on every labelled subject"
        elif every is not None:
            fold, why = (
                every,
                f"no fold holds out subject {subject or '(unknown)'}: the model of every labelled subject",
            )
        else:
            raise UsageError(
                f"no fold of {ws.root} holds out subject {subject or '(unknown)'}, and it has no model of every "
                f"labelled subject (a robot log or an mcap: source adds one, fold-robot or fold-unknown): "
                f"choose a fold with --fold N ({names})"
            )
    entry = workflow.current_entries(ws, graph).get(("fit", fold.name))
    if entry is None:
        raise UsageError(
            f"{ws.root} has no fitted model of {fold.name} (or it is out of date): "
            f"run `atcrf run --workspace {ws.root} --until fit` first"
        )
    return ChosenModel(fold, entry.path, why)


def learnt_segmentation(ws: Workspace, fold: Fold, method: str) -> SegmentationParams | None:
    """The segmentation terms the fold's `segment` step learnt, for the methods that segment the
    observed past online ('full', 'full_no_types'); None, with a note, when it has not run."""
    from pipeline import workflow
    from pipeline.steps.segment import PARAMS_FILE
    from stages.segmentation.params_file import load_params

    if method not in ONLINE_SEGMENTING:
        return None
    entry = workflow.current_entries(ws, workflow.build_graph(ws, until="segment")).get(("segment", fold.name))
    if entry is None or not (entry.path / PARAMS_FILE).is_file():
        print(
            f"note: {fold.name} has no learnt segmentation terms (run `atcrf run --workspace {ws.root} --until "
            f"segment`): {method} segments the past without its length prior and boundary evidence",
            file=sys.stderr,
        )
        return None
    return load_params(entry.path / PARAMS_FILE)


def anticipate_params(ws: Workspace) -> dict[str, Any]:
    """The workspace's parameters of the anticipate step (defaults where it sets none)."""
    from pipeline.steps.anticipate import STEP

    return STEP.resolve_params(ws.step_params().get(STEP.name, {}))


def choose_segmentation(session: Session, given: str | None, log: Path) -> str:
    from stages.detection.store import has_ground_truth

    labelled = has_ground_truth(session)
    if given == "ground_truth" and not labelled:
        raise UsageError(
            f"--segmentation ground_truth: {log} has no ground-truth segments (use --segmentation heuristic)"
        )
    return given or ("ground_truth" if labelled else "heuristic")


# --------------------------------------------------------------------------------------------
# The top-3 at one frame


def top_document(anticipations: list[Anticipation], session: Session, k: int = TOP_K) -> list[dict[str, Any]]:
    """Per horizon, the k best hypotheses: rank (0 = best), weight, the runs of future positions
    over which the sub-activity stays the same, and each object's affordance at the first future
    frame."""
    import numpy as np

    from schemas.vocab import AFFORDANCES, SUB_ACTIVITIES

    info = session.info
    out = []
    for a in anticipations:
        positions = a.future_positions()
        top = []
        for rank, h in enumerate(a.top(k)):
            starts = np.flatnonzero(np.diff(h.sub_activity, prepend=-1))
            ends = np.append(starts[1:], len(h.sub_activity)) - 1
            runs = [
                {
                    "first": int(positions[s]),
                    "last": int(positions[e]),
                    "sub_activity": SUB_ACTIVITIES[h.sub_activity[s]],
                }
                for s, e in zip(starts, ends)
            ]
            objects = [
                {"object_id": int(i), "object_type": t, "affordance": AFFORDANCES[int(x)]}
                for i, t, x in zip(info.object_ids, info.object_types, h.affordance[0])
            ]
            top.append({"rank": rank, "weight": float(h.weight), "sub_activity_runs": runs, "affordances": objects})
        out.append({"horizon_s": a.horizon_s, "future_frames": a.n_future, "top": top})
    return out


def print_top(doc: dict[str, Any]) -> None:
    print(
        f"session {doc['session']} observed until frame {doc['observed_until']} ({doc['observed_until_s']:.2f} s; "
        f"frames 0..{doc['frames'] - 1} at {doc['rate_hz']:g} Hz): {doc['method']} over the {doc['segmentation']} "
        f"segmentation, model of {doc['model']}"
    )
    for horizon in doc["horizons"]:
        print(f"horizon {horizon['horizon_s']:g} s ({horizon['future_frames']} future frames):")
        for h in horizon["top"]:
            runs = ", ".join(f"{r['sub_activity']} {r['first']}..{r['last']}" for r in h["sub_activity_runs"])
            objects = ", ".join(f"{o['object_id']}:{o['object_type']} {o['affordance']}" for o in h["affordances"])
            print(f"  rank {h['rank']}  weight {h['weight']:.3f}  {runs}" + (f"  | {objects}" if objects else ""))


# --------------------------------------------------------------------------------------------


def run(args: argparse.Namespace) -> int:
    from pipeline import workspace
    from schemas.messages import TOPIC_ANTICIPATION
    from stages.anticipation.methods import METHODS
    from stages.anticipation.models import AnticipationModel
    from stages.anticipation.motion import MotionModel
    from stages.anticipation.online import anticipate_methods
    from stages.anticipation.scoring import anticipation_tables
    from stages.anticipation.trajectory_outputs import trajectory_table
    from stages.anticipation.truth import frame_truth
    from stages.detection.model import DetectionModel
    from stages.export.annotate import write_annotated_mcap
    from stages.features.frame import frame_quantities
    from stages.resample import resample_session
    from stages.session_mcap import read_session_mcap

    if args.method not in METHODS:
        raise UsageError(f"--method {args.method}: unknown method (expected one of {', '.join(METHODS)})")
    if args.out is None and args.at is None:
        raise UsageError("atcrf anticipate: --out FILE.mcap is required unless --at FRAME is given")
    ws = workspace.load(args.workspace)
    params = anticipate_params(ws)
    horizons = list(dict.fromkeys(float(h) for h in (args.horizon or params["horizons_s"])))  # each once
    source = read_session_mcap(args.log)
    info = source.info
    segmentation = choose_segmentation(source, args.segmentation, args.log)
    chosen = choose_model(ws, info.subject, args.fold)
    detection, model = DetectionModel.load(chosen.folder), AnticipationModel.load(chosen.folder)
    motion = MotionModel.load(chosen.folder)  # the particle methods' (atcrf, full, full_no_types)
    session = resample_session(source, model.rate_hz)
    if session is not source:
        print(
            f"note: {args.log} is at {info.rate_hz:g} Hz: anticipated (and written) at the model's "
            f"{model.rate_hz:g} Hz, {source.n_frames} -> {session.n_frames} frames",
            file=sys.stderr,
        )
    if info.session_id in model.training_sessions:
        print(
            f"note: {chosen.fold.name} was trained on session {info.session_id}: not a held-out test", file=sys.stderr
        )
    if args.at is not None and args.at >= session.n_frames:
        raise UsageError(
            f"--at {args.at}: {args.log} has frames 0..{session.n_frames - 1} at {model.rate_hz:g} Hz "
            f"(expected a position in that range)"
        )
    try:
        anticipations = anticipate_methods(
            session,
            detection,
            model,
            [args.method],
            segmentation,
            horizons_s=horizons,
            every_s=params["every_s"],
            rate_hz=model.rate_hz,
            seed=params["seed"],
            at=None if args.at is None else [args.at],
            n_hypotheses=params["n_hypotheses"],
            motion=motion,
            n_particles=params["n_particles"],
            keep=params["keep_particles"],
            segmentation_params=learnt_segmentation(ws, chosen.fold, args.method),
            lookback_s=params["lookback_s"],
        )[args.method]
    except ValueError as exc:  # the session does not fit the model (objects, rate, thresholds)
        raise InputError(args.log, None if args.at is None else f"frame {args.at}", str(exc)) from None
    counts: dict[str, int] = {}
    if args.out is not None:
        truth = frame_truth(session.ground_truth, session.frames, session.n_objects)
        tables = anticipation_tables(
            anticipations, *truth, chosen.fold.number, info.subject, info.object_ids, k=params["top_k"]
        )
        moved = trajectory_table(
            anticipations, frame_quantities(session), chosen.fold.number, info.subject, info.object_ids, params["top_k"]
        )
        counts = write_annotated_mcap(args.out, session, [], (*tables, moved))
    doc: dict[str, Any] = {
        "session": info.session_id,
        "subject": info.subject,
        "method": args.method,
        "segmentation": segmentation,
        "model": chosen.fold.name,
        "fold": chosen.fold.number,
        "model_choice": chosen.why,
        "frames": session.n_frames,
        "rate_hz": model.rate_hz,
        "horizons_s": horizons,
        "out": None if args.out is None else str(args.out),
    }
    if args.at is not None:
        doc |= {
            "observed_until": args.at,
            "observed_until_s": args.at / model.rate_hz,
            "horizons": top_document(anticipations, session),
        }
        if args.json:
            print(json.dumps(doc, indent=1))
        else:
            print_top(doc)
            if args.out is not None:
                print(f"wrote {len(anticipations)} /anticipation messages to {args.out}")
        return 0
    points = len({a.observed_until for a in anticipations})
    doc |= {"anticipation_points": points, "messages": counts}
    if args.json:
        print(json.dumps(doc, indent=1))
        return 0
    print(
        f"anticipated session {info.session_id} ({session.n_frames} frames at {model.rate_hz:g} Hz) with "
        f"{args.method} over the {segmentation} segmentation, model of {chosen.fold.name} ({chosen.why}): "
        f"{points} points x {len(horizons)} horizons -> {counts.get(TOPIC_ANTICIPATION, 0)} /anticipation "
        f"messages in {args.out}"
    )
    return 0
