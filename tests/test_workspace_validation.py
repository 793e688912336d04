"""Sources and parameters are checked at init, status and run: a source without recordings of its
kind, or an [steps.*] entry that no step declares or of another type than its default, is a usage
error (exit 2) naming the source, or atcrf.toml and the key, before anything runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline import workspace
from pipeline.cli import main
from pipeline.sources import SourceSpec

TINY = {"subjects": [1], "activities": ["picking_objects"], "videos_per_activity": 1, "depth": False}


def init_fails(capsys, *argv: str) -> str:
    assert main(["init", *argv]) == 2
    return capsys.readouterr().err


def test_an_empty_file_named_bag_is_refused_at_init(tmp_path: Path, capsys) -> None:
    (tmp_path / "empty.bag").write_bytes(b"")
    err = init_fails(capsys, str(tmp_path / "ws"), "--source", f"rosbag:{tmp_path / 'empty.bag'}")
    assert f"source rosbag:{tmp_path / 'empty.bag'}" in err and "not a readable ROS bag" in err
    assert not (tmp_path / "ws" / workspace.CONFIG_FILE).exists()


def test_a_bag_without_messages_is_refused_at_init(tmp_path: Path, capsys) -> None:
    from rosbags.rosbag1 import Writer

    with Writer(tmp_path / "empty.bag"):
        pass
    err = init_fails(capsys, str(tmp_path / "ws"), "--source", f"rosbag:{tmp_path / 'empty.bag'}")
    assert f"{tmp_path / 'empty.bag'} has no messages" in err


def test_an_mcap_without_messages_and_a_folder_without_mcaps_are_refused(tmp_path: Path, capsys) -> None:
    from mcap.writer import Writer

    (tmp_path / "logs").mkdir()
    with open(tmp_path / "logs" / "s.mcap", "wb") as stream:
        writer = Writer(stream)
        writer.start()
        writer.finish()
    assert "s.mcap has no messages" in init_fails(capsys, str(tmp_path / "ws"), "--source", f"mcap:{tmp_path / 'logs'}")
    (tmp_path / "logs" / "s.mcap").unlink()
    err = init_fails(capsys, str(tmp_path / "ws"), "--source", f"mcap:{tmp_path / 'logs'}")
    assert f"source mcap:{tmp_path / 'logs'}: no session MCAP (*.mcap) found" in err


def test_a_cad120_root_without_videos_is_refused(tmp_path: Path, capsys) -> None:
    (tmp_path / "cad" / "Subject1_annotations" / "making_cereal").mkdir(parents=True)
    err = init_fails(capsys, str(tmp_path / "ws"), "--source", f"cad120:{tmp_path / 'cad'}")
    assert f"source cad120:{tmp_path / 'cad'}: no CAD-120 video found" in err
    (tmp_path / "other").mkdir()
    err = init_fails(capsys, str(tmp_path / "ws"), "--source", f"cad120:{tmp_path / 'other'}")
    assert f"source cad120:{tmp_path / 'other'}: " in err and "no Subject<N>_annotations folder" in err


def test_a_source_emptied_after_init_fails_status_and_run(tmp_path: Path, capsys) -> None:
    from rosbag_data import recording

    from stages.ingest.robot_bag_writer import write_robot_bag

    bag = tmp_path / "log.bag"
    write_robot_bag(bag, recording(10), "ros1")
    ws = workspace.init(tmp_path / "ws", [SourceSpec("rosbag", bag)])
    bag.write_bytes(b"")
    for command in ("status", "run"):
        assert main([command, "--workspace", str(ws.root)]) == 2
        assert f"source rosbag:{bag}: {bag}: not a readable ROS bag" in capsys.readouterr().err


def with_steps(tmp_path: Path, step: str, values: dict) -> Path:
    ws = workspace.init(tmp_path / "ws", [SourceSpec("simulated", None, TINY)])
    ws.steps[step] = {**ws.steps.get(step, {}), **values}
    ws.save()
    return ws.root


@pytest.mark.parametrize(
    ("step", "values", "message"),
    [
        ("fit", {"epsilon": "x"}, "[steps.fit] epsilon = 'x': expected a number (default 0.01)"),
        ("segment", {"top_k": 2.5}, "[steps.segment] top_k = 2.5: expected an integer (default 2)"),
        ("segment", {"top_k": True}, "[steps.segment] top_k = true: expected an integer (default 2)"),
        ("annotate", {"methods": "full"}, "[steps.annotate] methods = 'full': expected a list"),
        ("annotate", {"methods": [1]}, "[steps.annotate] methods = [1]: expected a list (a string each)"),
        ("fitt", {"C": 1.0}, "[steps.fitt]: unknown step (expected one of simulate, convert,"),
        ("fit", {"CC": 1.0}, "[steps.fit]: unknown parameter CC (expected one of C_grid, anticipation_contact_m,"),
        ("simulate", {"seed": 1}, "[steps.simulate]: the simulate step's parameters are those of the simulated"),
        (
            "respond",
            {"policies": ["markov", "full", "markov"]},
            "[steps.respond] policies = ['markov', 'full', 'markov']: 'markov' appears twice (expected each name once)",
        ),
        (
            "fit",
            {"anticipation_temperature": "hot"},
            "[steps.fit] anticipation_temperature = 'hot': expected 'auto' or a positive number (default 'auto')",
        ),
        (
            "fit",
            {"anticipation_particle_temperature": 0},
            "[steps.fit] anticipation_particle_temperature = 0: expected 'auto' or a positive number (default 'auto')",
        ),
    ],
)
def test_a_wrong_parameter_fails_status_and_run_naming_the_key(tmp_path: Path, capsys, step, values, message) -> None:
    root = with_steps(tmp_path, step, values)
    for command in ("status", "run"):
        assert main([command, "--workspace", str(root)]) == 2
        assert f"atcrf: {root / workspace.CONFIG_FILE}: {message}" in capsys.readouterr().err


@pytest.mark.parametrize(
    "values", [{"epsilon": 1}, {"anticipation_temperature": 2.0, "anticipation_particle_temperature": 4}]
)
def test_an_integer_stands_for_a_number_and_a_number_for_auto(tmp_path: Path, capsys, values) -> None:
    root = with_steps(tmp_path, "fit", values)
    assert main(["status", "--workspace", str(root)]) == 0
    assert "atcrf:" not in capsys.readouterr().err


def test_a_folder_of_logs_of_which_none_opens_is_refused_but_one_good_log_will_do(tmp_path: Path, capsys) -> None:
    from rosbag_data import recording

    from stages.ingest.robot_bag_writer import write_robot_bag

    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / "a.bag").write_bytes(b"")
    (logs / "b.bag").write_bytes(b"not a bag")
    err = init_fails(capsys, str(tmp_path / "ws"), "--source", f"rosbag:{logs}")
    assert f"source rosbag:{logs}: none of its 2 logs opens with messages ({logs / 'a.bag'}: not a readable" in err
    write_robot_bag(logs / "c.bag", recording(10), "ros1")
    assert main(["init", str(tmp_path / "ws"), "--source", f"rosbag:{logs}"]) == 0


def test_the_previous_releases_fixed_c_and_loss_are_read_as_one_point_grids(tmp_path: Path, capsys) -> None:
    """Workspaces made by an older `atcrf init` list fit's C and loss, which are now chosen."""
    ws = workspace.init(tmp_path / "ws", [SourceSpec("simulated", None, TINY)])
    ws.steps["fit"] = {"C": 0.1, "loss": "hamming"}  # as the previous release's init wrote them
    ws.save()
    root = ws.root
    assert main(["status", "--workspace", str(root)]) == 0
    err = capsys.readouterr().err
    assert "deprecated: " in err and "[steps.fit] C = 0.1; read as C_grid = [0.1]" in err
    assert "[steps.fit] loss = 'hamming'; read as losses = ['hamming']" in err
    assert workspace.load(root).steps["fit"] == {"C_grid": [0.1], "losses": ["hamming"]}
