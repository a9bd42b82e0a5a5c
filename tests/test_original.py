import gzip
import re
import shutil

import numpy as np
import pytest

from acteach.original import DATA, OriginalDataError, load_2019, load_2019_all
from acteach.experiments import SPECS


@pytest.fixture
def data(tmp_path):
    """A private copy of the 2019 data folder, to damage."""
    return shutil.copytree(DATA, tmp_path / "original_2019")


def test_the_forty_runs_load_as_the_books_records():
    experiments = load_2019_all()
    assert list(experiments) == list(SPECS)
    for tag, experiment in experiments.items():
        assert experiment.spec == SPECS[tag] and experiment.seeds == [0, 1, 2, 3, 4]
        for run in experiment.runs:
            assert run.tag == tag and run.spec_key == SPECS[tag].key()
            assert run.epochs == SPECS[tag].max_epoch
            assert run.diverged_at is None and run.parameter_hash == ""
            assert len(run.actor_loss) == len(run.critic_loss) == len(run.env_steps) == run.epochs
            assert all(isinstance(step, int) for step in run.env_steps) and np.all(np.diff(run.env_steps) > 0)
            assert 5 < run.wall_seconds < 1000
    assert sum(len(run.episode_returns) for experiment in experiments.values() for run in experiment.runs) == 100_250


def test_the_2019_counts():
    experiments = load_2019_all()
    solved = {tag: experiment.successes() for tag, experiment in experiments.items()}
    assert solved == {"BMCSP-A": 5, "BMCSPN-NoD-A": 4, "BBSPL-A": 3, "BSHA-A": 1, "OSPL-A": 1, "OSPL3L-A": 4,
                      "OSHA-A": 2, "OSTWO-H": 0}
    reached = {tag: sum(run.epochs_to_solve() is not None for run in experiment.runs)
               for tag, experiment in experiments.items()}
    assert list(reached.values()) == [5, 5, 4, 1, 3, 5, 3, 4]
    collapsed = {tag: [run.seed for run in experiment.runs if run.collapsed_at() is not None]
                 for tag, experiment in experiments.items()}
    assert {tag: seeds for tag, seeds in collapsed.items() if seeds} == {"BSHA-A": [1, 2, 3, 4], "OSHA-A": [0, 3]}
    recovered = experiments["OSHA-A"].runs[2]  # at the constant-action floor for epochs 2-9, then it learned
    assert max(recovered.average_return[1:9]) < 11 and round(recovered.final_return(), 1) == 193.8


def test_an_online_epoch_is_the_mean_of_its_fifty_episodes():
    for run in load_2019_all()["OSPL-A"].runs:
        episodes = np.array(run.episode_returns).reshape(run.epochs, SPECS["OSPL-A"].stage_size)
        assert np.allclose(episodes.mean(axis=1), run.average_return, atol=2e-5)


def test_the_configs_record_the_specs_epochs_and_batch_size():
    configs = sorted((DATA / "configs").glob("*.txt"))
    assert len(configs) == 40
    for path in configs:
        text = path.read_text()
        spec = load_2019(path.name.split("__")[0]).spec
        assert int(re.search(r"'max_epoch': (\d+)", text)[1]) == spec.max_epoch, path.name
        assert int(re.search(r"'batch_size_in_ts': (\d+)", text)[1]) == spec.batch_size, path.name


def test_one_experiment_by_either_name():
    assert load_2019("BMCSPL-A").spec.tag == "BMCSP-A"
    assert [run.average_return for run in load_2019("BSHA-A").runs] == [
        run.average_return for run in load_2019_all()["BSHA-A"].runs]
    with pytest.raises(KeyError, match="no 2019 runs of 'OSTWO-H-SL'"):
        load_2019("OSTWO-H-SL")


def test_every_call_returns_new_records():
    load_2019("OSPL-A").runs[0].average_return[0] = -1.0
    assert load_2019("OSPL-A").runs[0].average_return[0] > 0


def _edit_line(path, line, edit):
    """Apply ``edit`` to one line (1-based) of a text file, keeping its line endings."""
    lines = path.read_bytes().decode().splitlines(keepends=True)
    lines[line - 1] = edit(lines[line - 1])
    path.write_bytes("".join(lines).encode())


@pytest.mark.parametrize("line, edit, problem", [
    (1, lambda text: text.replace("global_step", "step"), "the header is not"),
    (7, lambda text: text.replace("BBSPL-A,BBSPL-A0,6,", "BBSPL-A,BBSPL-A0,7,"), "BBSPL-A0 epoch 7 follows epoch 5"),
    (9, lambda text: text.replace(",", ",,", 1), "9 fields, expected 8"),
    (12, lambda text: ",".join(text.split(",")[:5] + ["abc"] + text.split(",")[6:]),
     "batch_average_return is 'abc', not a finite number"),
    (13, lambda text: ",".join(text.split(",")[:6] + ["nan"] + text.split(",")[7:]), "actor_loss is 'nan'"),
    (14, lambda text: ",".join(text.split(",")[:5] + ["250.0"] + text.split(",")[6:]), "outside CartPole-v0's"),
    (15, lambda text: text.replace("BBSPL-A0", "BBSPL-A7"), "run BBSPL-A/BBSPL-A7 is not in runs.csv"),
])
def test_a_damaged_epochs_file_names_the_file_and_line(data, line, edit, problem):
    _edit_line(data / "epochs.csv", line, edit)
    with pytest.raises(OriginalDataError) as error:
        load_2019_all(data)
    assert str(error.value).startswith(f"{data / 'epochs.csv'}, line {line}: ")
    assert problem in str(error.value)


def test_a_missing_epoch_or_a_step_count_that_does_not_grow_is_found(data):
    path = data / "epochs.csv"
    original = path.read_bytes()
    lines = original.decode().splitlines(keepends=True)
    path.write_bytes("".join(lines[:-1]).encode())  # the last epoch of the last run is lost
    with pytest.raises(OriginalDataError, match=r"epochs.csv: OSTWO-H4 has 24 epochs, expected 25"):
        load_2019_all(data)
    path.write_bytes(original)
    _edit_line(path, 3, lambda text: text.replace(",6035,", ",3001,"))
    with pytest.raises(OriginalDataError, match=r"epochs.csv, line 3: global_step 3001 does not exceed"):
        load_2019_all(data)


def test_a_damaged_episodes_file_names_the_file_and_line(data):
    path = data / "episodes.csv.gz"
    text = gzip.decompress(path.read_bytes()).decode()
    lines = text.splitlines(keepends=True)
    lines[41] = lines[41].replace(".0\r\n", ".5e3\r\n")
    path.write_bytes(gzip.compress("".join(lines).encode()))
    with pytest.raises(OriginalDataError, match=r"episodes.csv.gz, line 42: return is 1?\d+500.0, outside"):
        load_2019_all(data)
    path.write_bytes(gzip.compress(text.encode())[:200_000])  # cut short
    with pytest.raises(OriginalDataError, match=r"episodes.csv.gz, line \d+: cannot be read"):
        load_2019_all(data)
    path.write_bytes(b"not gzip at all")
    with pytest.raises(OriginalDataError, match=r"episodes.csv.gz, line 1: cannot be read"):
        load_2019_all(data)


def test_a_damaged_runs_file_or_a_missing_file(data):
    _edit_line(data / "runs.csv", 4, lambda text: text.replace("BBSPL-A,BBSPL-A2", "BBSPL-A,BBSPL-A1"))
    with pytest.raises(OriginalDataError, match=r"runs.csv, line 4: run 'BBSPL-A1' is not a new run"):
        load_2019_all(data)
    _edit_line(data / "runs.csv", 4, lambda text: text.replace("BBSPL-A,BBSPL-A1", "BBSPL-X,BBSPL-X2"))
    with pytest.raises(OriginalDataError, match=r"runs.csv, line 4: unknown experiment 'BBSPL-X'"):
        load_2019_all(data)
    (data / "runs.csv").unlink()
    with pytest.raises(OriginalDataError, match=r"runs.csv: missing"):
        load_2019_all(data)


def test_the_data_folder_says_where_the_data_come_from():
    provenance = (DATA / "PROVENANCE.md").read_text()
    for fact in ("RedLeader962/LectureDirigeDRLimplementation", "9f526f6", "c2c52ce", "not seeded", "BMCSPL-A"):
        assert fact in provenance


def test_a_file_changed_after_loading_is_read_again(data):
    assert load_2019_all(data)["BBSPL-A"].runs[0].average_return[1] == pytest.approx(25.07438)
    _edit_line(data / "epochs.csv", 3, lambda text: text.replace(",25.07438,", ",26.07438,"))
    assert load_2019_all(data)["BBSPL-A"].runs[0].average_return[1] == pytest.approx(26.07438)
