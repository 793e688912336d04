"""`atcrf anticipate`: a session MCAP of a fitted workspace and a converted robot log in no fold
anticipated into MCAPs that mcap's reader (with the embedded schema alone) and rosbags decode,
one /anticipation message per point and horizon; the model chosen by the session's subject;
`--at F --json` the top-3 that anticipate_session gives at F; the errors, named."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from robot_sessions import session_at
from test_export_anticipation import rosbags_messages
from workspaces import atcrf

from pipeline import workflow, workspace
from pipeline.cli import main
from schemas import messages as m
from schemas.vocab import AFFORDANCES, SUB_ACTIVITIES
from stages.anticipation.methods import METHODS
from stages.anticipation.models import AnticipationModel
from stages.anticipation.online import anticipate_session, anticipation_points
from stages.detection.model import DetectionModel
from stages.resample import resample_session
from stages.session import Session
from stages.session_mcap import read_session_mcap, write_session_mcap

HORIZONS = (1.0, 3.0, 10.0)


def session_mcap(path: Path, session: Session, **info) -> Path:
    """`session` with `info` fields replaced, written as a session MCAP at `path`."""
    write_session_mcap(path, dataclasses.replace(session, info=dataclasses.replace(session.info, **info)))
    return path


def init(ws: Path, *sources: str) -> Path:
    argv = ["init", "--workspace", ws, "--simulate", "--subjects", "1,3", "--activities", "arranging_objects"]
    argv += ["--videos-per-activity", "1", *(a for s in sources for a in ("--source", s))]
    assert main([str(a) for a in argv]) == 0
    config = ws / "atcrf.toml"
    config.write_text(config.read_text().replace("max_iterations = 300", "max_iterations = 5"))
    return ws


def robot_log(folder: Path, seed: int) -> Path:
    """A simulated robot log (`atcrf simulate robot`) of its own folder."""
    assert main(["simulate", "robot", "--out", str(folder), "--count", "1", "--seed", str(seed)]) == 0
    (bag,) = folder.glob("*.bag")
    return bag


def test_errors_name_the_method_the_missing_fit_and_the_missing_ground_truth(tmp_path: Path, capsys) -> None:
    ws = init(tmp_path / "ws")  # sessions known, nothing run
    capsys.readouterr()
    labelled = session_mcap(tmp_path / "s1.mcap", session_at(14.0), subject="Subject1")
    unlabelled = session_mcap(tmp_path / "u.mcap", session_at(14.0), subject="Subject1", session_id="u")
    write_session_mcap(unlabelled, dataclasses.replace(read_session_mcap(unlabelled), ground_truth=None))
    out = tmp_path / "out.mcap"

    code, _, err = atcrf(capsys, "anticipate", labelled, "--workspace", ws, "--out", out, "--method", "psychic")
    assert code == 2
    assert "--method psychic: unknown method" in err and ", ".join(METHODS) in err

    code, _, err = atcrf(capsys, "anticipate", labelled, "--workspace", ws, "--out", out)
    assert code == 2
    assert "no fitted model of fold-Subject1" in err
    assert f"run `atcrf run --workspace {ws.resolve()} --until fit`" in err

    args = ("anticipate", unlabelled, "--workspace", ws, "--at", "3", "--segmentation", "ground_truth")
    code, _, err = atcrf(capsys, *args)
    assert code == 2 and f"--segmentation ground_truth: {unlabelled} has no ground-truth segments" in err

    code, _, err = atcrf(capsys, "anticipate", labelled, "--workspace", ws)
    assert code == 2 and "--out FILE.mcap is required unless --at FRAME is given" in err
    code, _, err = atcrf(capsys, "anticipate", tmp_path / "nothing.mcap", "--workspace", ws, "--at", "3")
    assert code == 1 and "no such file" in err
    assert not out.exists()


@dataclasses.dataclass(frozen=True)
class Fitted:
    ws: Path
    subject1: Path  # the session MCAP of Subject1's video (convert's)

    def model(self, fold: str) -> tuple[DetectionModel, AnticipationModel]:
        ws = workspace.load(self.ws)
        entry = workflow.current_entries(ws, workflow.build_graph(ws, until="fit"))[("fit", fold)]
        return DetectionModel.load(entry.path), AnticipationModel.load(entry.path)


def fit(ws: Path) -> Fitted:
    assert main(["run", "--workspace", str(ws), "--until", "fit", "--quiet"]) == 0
    mcaps = (ws / "results" / "mcap").glob("*.mcap")
    return Fitted(ws, next(p for p in mcaps if read_session_mcap(p).info.subject == "Subject1"))


@pytest.fixture(scope="module")
def fitted(tmp_path_factory) -> Fitted:
    """Subjects 1 and 3, one simulated video each, fitted: folds fold-Subject1 and fold-Subject3."""
    return fit(init(tmp_path_factory.mktemp("anticipate") / "ws"))


def embedded_schema_messages(path: Path) -> list:
    """/anticipation decoded with mcap's reader and a ROS 2 typestore made from nothing but the
    schema text the file embeds, once per schema (what a generic ROS 2 MCAP reader does)."""
    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    stores: dict[int, object] = {}
    out = []
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=[m.TOPIC_ANTICIPATION]):
            assert (schema.encoding, channel.message_encoding, schema.name) == ("ros2msg", "cdr", m.ANTICIPATION)
            if schema.id not in stores:
                stores[schema.id] = store = get_typestore(Stores.EMPTY)
                store.register(get_types_from_msg(schema.data.decode(), schema.name))
            decoded = stores[schema.id].deserialize_cdr(message.data, schema.name)
            assert message.log_time == m.nanoseconds(decoded.header.stamp)
            out.append(decoded)
    return out


def anticipate_json(capsys, fitted: Fitted, log: Path, *argv) -> dict:
    capsys.readouterr()  # what earlier commands printed
    code, out, err = atcrf(capsys, "anticipate", log, "--workspace", fitted.ws, "--json", *argv)
    assert code == 0, err
    return json.loads(out)


def expected_messages(fitted: Fitted, log: Path, fold: str, segmentation: str) -> tuple[Session, list]:
    detection, model = fitted.model(fold)
    session = resample_session(read_session_mcap(log), model.rate_hz)
    return session, anticipate_session(session, detection, model, "atcrf_discrete", segmentation, HORIZONS)


def check_output(path: Path, session: Session, anticipations: list, read) -> None:
    """One message per anticipation point and horizon, each the top-3 of anticipate_session's
    anticipation there, after the session's own messages."""
    decoded = read(path)
    points = anticipation_points(session, 0.5, 14.0)
    assert [(msg.observed_until_position, msg.horizon_s) for msg in decoded] == [
        (t, h) for t in points for h in HORIZONS
    ]
    assert len(decoded) == len(anticipations)
    for msg, a in zip(decoded, anticipations):
        assert (msg.observed_until_position, msg.horizon_s, msg.method) == (a.observed_until, a.horizon_s, a.method)
        assert [(h.rank, h.weight) for h in msg.hypotheses] == [(r, h.weight) for r, h in enumerate(a.top(3))]
        best = msg.hypotheses[0].runs
        frames = [r.sub_activity for r in best for _ in range(r.last_position - r.first_position + 1)]
        assert frames == [SUB_ACTIVITIES[s] for s in a.hypotheses[0].sub_activity]
        assert m.nanoseconds(msg.observed_until_stamp) == session.stamps_ns[a.observed_until]
    with open(path, "rb") as f:
        from mcap.reader import make_reader

        counts: dict[str, int] = {}
        for _, channel, _ in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts[m.TOPIC_SKELETON] == session.n_frames and counts[m.TOPIC_SESSION] == 1


def test_a_session_mcap_of_the_workspace_with_the_fold_that_held_its_subject_out(
    fitted: Fitted, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "s1.mcap"
    doc = anticipate_json(capsys, fitted, fitted.subject1, "--out", out)
    assert (doc["model"], doc["fold"], doc["segmentation"], doc["method"]) == (
        "fold-Subject1",
        "1",
        "ground_truth",
        "atcrf_discrete",
    )
    session, anticipations = expected_messages(fitted, fitted.subject1, "fold-Subject1", "ground_truth")
    assert doc["messages"][m.TOPIC_ANTICIPATION] == len(anticipations) == doc["anticipation_points"] * 3
    for read in (embedded_schema_messages, rosbags_messages):
        check_output(out, session, anticipations, read)
    assert not list(tmp_path.glob(".*.tmp"))  # written atomically: nothing left beside it


@pytest.mark.slow
def test_a_robot_log_in_no_fold_gets_the_model_of_every_labelled_subject(tmp_path: Path, capsys) -> None:
    robot_log(tmp_path / "robot", seed=1)  # the workspace's robot source: fold-robot, trained on both subjects
    fitted = fit(init(tmp_path / "ws", f"rosbag:{tmp_path / 'robot'}"))
    other = robot_log(tmp_path / "other_robot", seed=2)  # in no fold
    assert main(["convert", "rosbag", str(other), "--out", str(tmp_path / "converted")]) == 0
    (robot,) = (tmp_path / "converted").glob("*.mcap")
    out = tmp_path / "robot.mcap"
    doc = anticipate_json(capsys, fitted, robot, "--out", out)
    assert (doc["subject"], doc["model"], doc["segmentation"], doc["rate_hz"]) == (
        "robot",
        "fold-robot",
        "ground_truth",
        14.0,
    )
    session, anticipations = expected_messages(fitted, robot, "fold-robot", "ground_truth")
    assert read_session_mcap(robot).info.rate_hz == pytest.approx(30.0)  # resampled, and written at 14 Hz
    for read in (embedded_schema_messages, rosbags_messages):
        check_output(out, session, anticipations, read)
    # a subject that no fold holds out: the model of every labelled subject, too
    stranger = session_mcap(tmp_path / "s5.mcap", read_session_mcap(fitted.subject1), subject="Subject5")
    doc = anticipate_json(capsys, fitted, stranger, "--at", "30")
    assert doc["model"] == "fold-robot" and "every labelled subject" in doc["model_choice"]
    code, _, err = atcrf(capsys, "anticipate", stranger, "--workspace", fitted.ws, "--at", 0, "--fold", "9")
    assert code == 2 and "--fold 9" in err and "fold-Subject1, fold-Subject3, fold-robot" in err


def test_at_prints_the_top3_that_anticipate_session_gives(fitted: Fitted, tmp_path: Path, capsys) -> None:
    at = 60
    doc = anticipate_json(capsys, fitted, fitted.subject1, "--at", at, "--horizon", "1", "10", "1")
    detection, model = fitted.model("fold-Subject1")
    session = read_session_mcap(fitted.subject1)
    expected = anticipate_session(session, detection, model, "atcrf_discrete", "ground_truth", (1.0, 10.0), at=[at])
    assert (doc["observed_until"], doc["out"], [h["horizon_s"] for h in doc["horizons"]]) == (at, None, [1.0, 10.0])
    for horizon, a in zip(doc["horizons"], expected):
        assert horizon["future_frames"] == a.n_future == round(a.horizon_s * 14)
        assert len(horizon["top"]) == len(a.top(3))
        for shown, (rank, h) in zip(horizon["top"], enumerate(a.top(3))):
            assert (shown["rank"], shown["weight"]) == (rank, h.weight)
            runs = shown["sub_activity_runs"]
            assert runs[0]["first"] == at + 1 and runs[-1]["last"] == at + a.n_future
            frames = [r["sub_activity"] for r in runs for _ in range(r["last"] - r["first"] + 1)]
            assert frames == [SUB_ACTIVITIES[s] for s in h.sub_activity]
            assert all(a_["sub_activity"] != b["sub_activity"] for a_, b in zip(runs, runs[1:]))  # maximal runs
            assert [(o["object_id"], o["affordance"]) for o in shown["affordances"]] == [
                (i, AFFORDANCES[x]) for i, x in zip(session.info.object_ids, h.affordance[0])
            ]

    assert len(doc["horizons"][-1]["top"]) == 3  # at 10 s the futures differ

    code, text, _ = atcrf(capsys, "anticipate", fitted.subject1, "--workspace", fitted.ws, "--at", at)
    assert code == 0 and text.count("rank 0") == 3 and "horizon 10 s (140 future frames)" in text

    out = tmp_path / "at.mcap"  # --out with --at: that one anticipation's messages
    anticipate_json(capsys, fitted, fitted.subject1, "--at", at, "--out", out)
    assert [(msg.observed_until_position, msg.horizon_s) for msg in rosbags_messages(out)] == [
        (at, h) for h in HORIZONS
    ]

    doc = anticipate_json(capsys, fitted, fitted.subject1, "--at", at, "--fold", "3", "--method", "markov")
    assert (doc["model"], doc["method"]) == ("fold-Subject3", "markov")


def test_at_out_of_range_an_unknown_fold_and_a_subject_without_model_are_usage_errors(
    fitted: Fitted, tmp_path: Path, capsys
) -> None:
    n = read_session_mcap(fitted.subject1).n_frames
    code, _, err = atcrf(capsys, "anticipate", fitted.subject1, "--workspace", fitted.ws, "--at", n)
    assert code == 2 and f"--at {n}: " in err and f"has frames 0..{n - 1} at 14 Hz" in err
    code, _, err = atcrf(capsys, "anticipate", fitted.subject1, "--workspace", fitted.ws, "--at", 0, "--fold", "9")
    assert code == 2 and "--fold 9: " in err and "no such fold (expected one of fold-Subject1, fold-Subject3)" in err
    stranger = session_mcap(tmp_path / "s5.mcap", read_session_mcap(fitted.subject1), subject="Subject5")
    code, _, err = atcrf(capsys, "anticipate", stranger, "--workspace", fitted.ws, "--at", 0)
    assert code == 2 and "no fold of" in err and "holds out subject Subject5" in err


@pytest.mark.parametrize("method", ["atcrf", "full"])
def test_the_particle_methods_anticipate_with_the_folds_motion_model(
    fitted: Fitted, tmp_path: Path, capsys, method: str
) -> None:
    from stages.anticipation.motion import MotionModel
    from stages.anticipation.online import anticipate_methods
    from stages.export.anticipation_messages import trajectories_from_messages

    at = 60
    out = tmp_path / f"{method}.mcap"
    doc = anticipate_json(capsys, fitted, fitted.subject1, "--at", at, "--method", method, "--out", out)
    ws = workspace.load(fitted.ws)
    entry = workflow.current_entries(ws, workflow.build_graph(ws, until="fit"))[("fit", "fold-Subject1")]
    detection, model = fitted.model("fold-Subject1")
    session = read_session_mcap(fitted.subject1)
    expected = anticipate_methods(
        session,
        detection,
        model,
        [method],
        "ground_truth",
        HORIZONS,
        at=[at],
        motion=MotionModel.load(entry.path),
        n_particles=40,
        keep=20,
    )[method]
    assert [[s["weight"] for s in h["top"]] for h in doc["horizons"]] == [
        [x.weight for x in a.top(3)] for a in expected
    ]
    decoded = rosbags_messages(out)
    moved = trajectories_from_messages(decoded, session.info.session_id, session.info.subject)
    with_paths = [(a.horizon_s, r) for a in expected for r, h in enumerate(a.top(3)) if h.trajectory is not None]
    assert moved.num_rows == len(with_paths) > 0
    horizon, rank = moved.column("horizon_s")[0].as_py(), moved.column("rank")[0].as_py()
    first = next(a for a in expected if a.horizon_s == horizon).top(3)[rank]
    assert np.allclose(np.reshape(moved.column("positions")[0].as_py(), (-1, 3)), first.trajectory)
